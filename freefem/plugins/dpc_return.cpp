// dpc_return.cpp -- FreeFEM plugin: the stress return of the density-dependent Drucker-Prager Cap
// (Mazor et al. 2018, Eqs. 1-5, Abaqus form) for many material points at once.
//
// The project's only return map in FreeFEM: freefem/common/dpc_return.idp wraps it for the
// closed-die verification case and the roll FEM. It is a line-by-line port of the Python reference
// workflow_scripts/materials/dpc.py (return_map_pq, _apex_return, stress_update_single,
// stress_update): same surfaces, flow rule, secant elasticity, Newton iteration, bounds, tension
// apex and substepping, so the two agree to the return tolerance. Why compiled: FreeFEM runs its
// own functions interpreted (~1 ms per plastic return), and FE-expression versions of the
// Newton iteration cost ~30 us per cell and residual; here a return takes a few microseconds.
//
// Built by workflow_scripts/common/freefem.py (ff-c++, on first use; the .so is not in git).
//
// FreeFEM interface (load "dpc_return"):
//   long dpcReturnPQ(real[int,int] &S, real[int] &M)
//       rows = points; columns in: 0 evtr (-tr eps_e trial), 1 eqtr (sqrt(2/3 e:e) trial), 2 rho_n;
//       out: 3 p, 4 q, 5 rho, 6 dv, 7 ds, 8 region (0 elastic, 1 shear, 2 transition, 3 cap),
//       9 Newton iterations (-1: not converged). Returns the number of points that did not converge.
//   long dpcStressUpdate(real[int,int] &S, real[int] &M)
//       columns in/out: 0-5 stress [xx, yy, zz, xy, yz, zx] (Pa, tension positive), 6 plastic
//       relative density; in: 7-12 strain increment (tensor components); out: 13 region,
//       14 trial p, 15 trial q of the last substep (Pa), 16 K, 17 G at the new density (Pa),
//       18 substeps used (-1: failed even with the most). Returns the failed points.
//   M = [rhoMin, rhoMax, alpha, refuseOutOfRange, returnTol, returnMaxIter, maxSubsteps,
//        apexMaxIter, apexPinned, then for cohesion, friction angle, cap eccentricity, p_b,
//        Young's modulus, Poisson's ratio: kind (0 poly, 1 exp_poly), c0, c1, c2, c3,
//        densityFloor, floorFade]  (41 values; densityFloor 0: no floor, see dilatancy());
//       refuseOutOfRange: 0 clamp, 1 refuse, 2 clamp but keep p_b and d hardening above rhoMax
//       (a development option of bench/dpc_roll2d.edp)
//   long dpcStressTangent(real[int,int] &S, real[int] &M, real[int,int] &T)
//       dpcStressUpdate plus the tangent d sigma / d increment in T (9 columns: plane strain
//       [xx, yy, xy]; 36: all six); column 18 of S in: the fewest substeps (or minus the exact number).
//   long dpcReturnClampCount()  density evaluations clamped to [rhoMin, rhoMax] since the load.
#include "ff++.hpp"
#include <cmath>
#include <algorithm>

namespace {

const int nHeader = 9, nFunctions = 6, nMaterial = nHeader + 5 * nFunctions + 2;
long clampCount = 0;

struct Material {
  double rhoMin, rhoMax, alpha, tol, floor, fade;
  int refuse, maxIter, maxSub, apexIter, apexPinned;
  int kind[nFunctions];
  double c[nFunctions][4];
};

struct Params { double d, beta, tb, R, pb, pa, qs, c, K, G; };

Material readMaterial(const KN<double> &m) {
  if (m.N() != nMaterial) ExecError("dpc_return: the material vector must have 41 values");
  Material mat;
  mat.rhoMin = m[0]; mat.rhoMax = m[1]; mat.alpha = m[2]; mat.refuse = int(m[3]);
  mat.tol = m[4]; mat.maxIter = int(m[5]); mat.maxSub = int(m[6]); mat.apexIter = int(m[7]);
  mat.apexPinned = int(m[8]);
  for (int f = 0; f < nFunctions; ++f) {
    mat.kind[f] = int(m[nHeader + 5 * f]);
    for (int k = 0; k < 4; ++k) mat.c[f][k] = m[nHeader + 5 * f + 1 + k];
  }
  mat.floor = m[nHeader + 5 * nFunctions]; mat.fade = m[nHeader + 5 * nFunctions + 1];
  if (mat.floor > 0.0 && !(mat.fade > 0.0)) ExecError("dpc_return: dpcFloorFade must be > 0 with a density floor");
  return mat;
}

double form(const Material &m, int f, double r) {
  double v = m.c[f][0] + r * (m.c[f][1] + r * (m.c[f][2] + r * m.c[f][3]));
  return m.kind[f] == 1 ? std::exp(v) : v;
}

// all parameters at one density (dpc.py _params, elastic_moduli); outside the range clamped or refused
Params params(const Material &m, double rho) {
  double r = rho, harden = 1.0;
  if (!(r >= m.rhoMin && r <= m.rhoMax)) {
    if (m.refuse == 1) ExecError("dpc_return: relative density outside the valid range of the material "
                                 "(dpcRefuseOutOfRange = 1)");
    ++clampCount;
    r = std::min(std::max(r, m.rhoMin), m.rhoMax);
    // refuse = 2 (development option): above the range p_b and d keep hardening as the power law
    // rho^k with p_b's end slope k = d ln p_b / d ln rho (beta, R and the elasticity stay clamped)
    if (m.refuse == 2 && rho > m.rhoMax) {
      const double e = 1e-4;
      double k = std::log(form(m, 3, m.rhoMax) / form(m, 3, m.rhoMax * (1.0 - e))) / -std::log(1.0 - e);
      harden = std::pow(rho / m.rhoMax, k);
    }
  }
  Params P;
  P.d = form(m, 0, r) * harden; P.beta = form(m, 1, r); P.R = form(m, 2, r); P.pb = form(m, 3, r) * harden;
  double E = form(m, 4, r), nu = form(m, 5, r);
  P.tb = std::tan(P.beta);
  P.pa = (P.pb - P.R * P.d) / (1.0 + P.R * P.tb);
  P.qs = P.d + P.pa * P.tb;
  P.c = 1.0 + m.alpha - m.alpha / std::cos(P.beta);
  P.K = E / (3.0 * (1.0 - 2.0 * nu));
  P.G = E / (2.0 * (1.0 + nu));
  return P;
}

int region(const Material &m, const Params &P, double p) {
  if (p >= P.pa) return 3;
  if (p >= P.pa - m.alpha * P.qs * std::sin(P.beta)) return 2;
  return 1;
}

// composite yield function, a stress distance (dpc.py yield_function)
double yieldF(const Material &m, const Params &P, double p, double q) {
  int reg = region(m, P, p);
  if (reg == 3) return std::hypot((p - P.pa) * P.c / P.R, q) - P.c * P.qs;
  if (reg == 2) {
    double qc = (1.0 - m.alpha / std::cos(P.beta)) * P.qs, rt = m.alpha * P.qs;
    if (q >= qc) return std::hypot(p - P.pa, q - qc) - rt;
    return q - (qc + std::sqrt(std::max(rt * rt - (p - P.pa) * (p - P.pa), 0.0)));
  }
  return (q - p * P.tb - P.d) * std::cos(P.beta);
}

// the shear side's dilatancy factor at density rho (dpc.py dilatancy_factor): 1 without a floor,
// else the smoothstep from 0 at the floor to 1 at floor + fade
double dilatancy(const Material &m, double rho) {
  if (m.floor <= 0.0) return 1.0;
  double s = std::min(std::max((rho - m.floor) / m.fade, 0.0), 1.0);
  return s * s * (3.0 - 2.0 * s);
}

// unit flow direction (dpc.py flow_direction) at density rho
void flow(const Material &m, const Params &P, double rho, double p, double q, double &nv, double &nq) {
  if (p >= P.pa) { nv = p - P.pa; nq = (P.R / P.c) * (P.R / P.c) * q; }
  else { nv = -(P.pa - p) * P.tb * P.tb * dilatancy(m, rho); nq = q / (P.c * P.c); }
  double n = std::hypot(nv, nq);
  if (n > 0) { nv /= n; nq /= n; } else { nv = 1.0; nq = 0.0; }
}

// a returned state and the material at its density (evaluated once: params() is the hot path)
struct Point { double p, q, rho; Params P; };

inline double &at(KNM<double> &s, long i, long j) { return s(i, j); }

Point returnState(const Material &m, double dv, double ds, double evtr, double eqtr, double rhon) {
  double rho = rhon * std::exp(dv);
  Params P = params(m, rho);
  return {P.K * (evtr - dv), 3.0 * P.G * (eqtr - ds), rho, P};
}

void residual(const Material &m, double dv, double ds, double evtr, double eqtr, double rhon, double scale,
              double r[2]) {
  Point s = returnState(m, dv, ds, evtr, eqtr, rhon);
  double nv, nq;
  flow(m, s.P, s.rho, s.p, s.q, nv, nq);
  r[0] = yieldF(m, s.P, s.p, s.q) / scale;
  r[1] = dv * nq - ds * nv;
}

struct Result { double p, q, rho, dv, ds; int region, iterations; };

// the tension apex (dpc.py _apex_return); false if the fixed point does not settle
bool apexReturn(const Material &m, double evtr, double eqtr, double rhon, Result &out) {
  auto apexDv = [&](double rho, double &pApex) {
    Params P = params(m, rho);
    pApex = -P.d / P.tb;
    return evtr - pApex / P.K;
  };
  double p, dv = apexDv(rhon, p);
  for (int it = 0; it < m.apexIter; ++it) {
    double dvNew = apexDv(rhon * std::exp(dv), p);
    if (std::abs(dvNew - dv) <= 1e-14 * std::max(1.0, std::abs(dv))) {
      double rho = rhon * std::exp(dvNew);
      out = {p, 0.0, rho, dvNew, std::max(eqtr, 0.0), region(m, params(m, rho), p), 0};
      return true;
    }
    dv = dvNew;
  }
  return false;
}

// Newton iteration of the backward-Euler return from the guess (x0, x1) = (dv, ds) (dpc.py
// _return_newton); true if converged. it: iterations; pinnedApex: stopped with q pinned at 0 on a
// tensile trial (the apex return takes over)
bool newtonReturn(const Material &m, const Params &P0, double evtr, double eqtr, double rhon,
                  double &x0, double &x1, double r[2], int &it, bool &pinnedApex) {
  double K = P0.K, G = P0.G, scale = P0.pb;
  double dsmax = std::max(eqtr, 0.0), dvmax = evtr + P0.d / (P0.tb * K);
  double ptr = K * evtr, qtr = 3.0 * G * eqtr, nv, nq;
  flow(m, P0, rhon, ptr, qtr, nv, nq);
  double stiff = K * nv * nv + 3.0 * G * nq * nq;
  double rp[2], rt[2];
  residual(m, x0, x1, evtr, eqtr, rhon, scale, r);
  double hmin = 1e-7 * scale / std::max(K, G);
  int pinned = 0;
  bool tensile = dvmax < 0.0;   // the trial pressure is below the apex -d / tan(beta)
  pinnedApex = false;
  for (it = 0; it < m.maxIter; ++it) {
    if (std::abs(r[0]) <= m.tol && std::abs(r[1]) <= m.tol) break;
    pinned = (x1 >= dsmax * (1.0 - 1e-12)) ? pinned + 1 : 0;
    if (pinned >= m.apexPinned && tensile) break;
    double J[2][2], h;
    h = std::max(std::max(1e-7 * std::abs(x0), hmin), 1e-14);
    residual(m, x0 + h, x1, evtr, eqtr, rhon, scale, rp);
    J[0][0] = (rp[0] - r[0]) / h; J[1][0] = (rp[1] - r[1]) / h;
    h = std::max(std::max(1e-7 * std::abs(x1), hmin), 1e-14);
    residual(m, x0, x1 + h, evtr, eqtr, rhon, scale, rp);
    J[0][1] = (rp[0] - r[0]) / h; J[1][1] = (rp[1] - r[1]) / h;
    double det = J[0][0] * J[1][1] - J[0][1] * J[1][0], d0, d1;
    if (std::abs(det) > 1e-300) {
      d0 = (-r[0] * J[1][1] + r[1] * J[0][1]) / det;
      d1 = (-r[1] * J[0][0] + r[0] * J[1][0]) / det;
    } else { d0 = -r[0] * nv * scale / stiff; d1 = -r[0] * nq * scale / stiff; }
    double step = 1.0, norm0 = std::hypot(r[0], r[1]), t0, t1;
    while (true) {
      t0 = std::min(x0 + step * d0, dvmax);
      t1 = std::min(std::max(x1 + step * d1, 0.0), dsmax);
      residual(m, t0, t1, evtr, eqtr, rhon, scale, rt);
      if (std::hypot(rt[0], rt[1]) < (1.0 - 1e-4 * step) * norm0 || step < 1e-6) break;
      step *= 0.5;
    }
    x0 = t0; x1 = t1; r[0] = rt[0]; r[1] = rt[1];
  }
  bool converged = std::abs(r[0]) <= m.tol && std::abs(r[1]) <= m.tol;
  pinnedApex = !converged && tensile && x1 >= dsmax * (1.0 - 1e-12);
  return converged;
}

// backward-Euler return (dpc.py return_map_pq); iterations -1 if not converged
Result returnPQ(const Material &m, double evtr, double eqtr, double rhon) {
  Params P0 = params(m, rhon);
  double ptr = P0.K * evtr, qtr = 3.0 * P0.G * eqtr;
  double f0 = yieldF(m, P0, ptr, qtr);
  if (f0 <= 0.0) return {ptr, qtr, rhon, 0.0, 0.0, 0, 0};
  double K = P0.K, G = P0.G;
  double dsmax = std::max(eqtr, 0.0), dvmax = evtr + P0.d / (P0.tb * K);
  double nv, nq;
  flow(m, P0, rhon, ptr, qtr, nv, nq);
  double stiff = K * nv * nv + 3.0 * G * nq * nq, lam = f0 / stiff;
  double x0 = std::min(lam * nv, 0.5 * dvmax), x1 = std::min(std::max(lam * nq, 0.0), dsmax);
  double r[2];
  int it;
  bool pinnedApex;
  bool converged = newtonReturn(m, P0, evtr, eqtr, rhon, x0, x1, r, it, pinnedApex);
  Result out;
  if (pinnedApex && apexReturn(m, evtr, eqtr, rhon, out)) {
    out.iterations = it;
    return out;
  }
  if (!converged && !pinnedApex) {
    // continuation (dpc.py return_map_pq): the same return for the trial scaled by lambda from the
    // yield point (lambda_y, F = 0) to 1, each solve starting from the previous solution. The
    // answer is the same backward-Euler state, only found from a better guess.
    double lo = 0.0, hi = 1.0;
    for (int b = 0; b < 60; ++b) {
      double mid = 0.5 * (lo + hi);
      (yieldF(m, P0, P0.K * mid * evtr, 3.0 * P0.G * mid * eqtr) > 0.0 ? hi : lo) = mid;
    }
    for (int levels = 4; levels <= 64 && !converged; levels *= 4) {
      double y0 = 0.0, y1 = 0.0;
      bool ok = true;
      int total = 0;
      for (int k = 1; k <= levels && ok; ++k) {
        double l = lo + (1.0 - lo) * k / levels;
        bool pa;
        ok = newtonReturn(m, P0, l * evtr, l * eqtr, rhon, y0, y1, r, it, pa);
        total += it;
      }
      if (ok) { converged = true; x0 = y0; x1 = y1; it = total; }
    }
  }
  Point s = returnState(m, x0, x1, evtr, eqtr, rhon);
  out = {s.p, s.q, s.rho, x0, x1, region(m, s.P, s.p), converged ? it : -1};
  if (!(std::isfinite(s.p) && std::isfinite(s.q) && std::isfinite(s.rho))) out.iterations = -1;
  return out;
}

// one tensor update (dpc.py stress_update_single): sig in/out, de increment, rho in/out
bool updateOnce(const Material &m, double sig[6], const double de[6], double &rho, Result &ret,
                double &ptr, double &qtr) {
  Params P = params(m, rho);
  double pn = -(sig[0] + sig[1] + sig[2]) / 3.0, trDe = de[0] + de[1] + de[2];
  double e[6];
  for (int i = 0; i < 6; ++i) e[i] = sig[i] / (2.0 * P.G) + de[i];
  for (int i = 0; i < 3; ++i) e[i] += pn / (2.0 * P.G) - trDe / 3.0;
  double evtr = pn / P.K - trDe;
  double eqtr = std::sqrt(2.0 / 3.0 * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
                                      + 2.0 * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5])));
  ptr = P.K * evtr; qtr = 3.0 * P.G * eqtr;
  ret = returnPQ(m, evtr, eqtr, rho);
  if (ret.iterations < 0) return false;
  double scl = eqtr > 0 ? ret.q / (1.5 * eqtr) : 0.0;
  for (int i = 0; i < 6; ++i) sig[i] = e[i] * scl;
  for (int i = 0; i < 3; ++i) sig[i] -= ret.p;
  rho = ret.rho;
  for (int i = 0; i < 6; ++i) if (!std::isfinite(sig[i])) return false;   // (the apex path has no check of its own)
  return std::isfinite(rho);
}

long dpcReturnPQ(KNM<double> *const &S, KN<double> *const &M) {
  Material m = readMaterial(*M);
  KNM<double> &s = *S;
  if (s.M() < 10) ExecError("dpcReturnPQ: the state matrix needs 10 columns");
  long failed = 0;
  for (long k = 0; k < s.N(); ++k) {
    Result r = returnPQ(m, at(s, k, 0), at(s, k, 1), at(s, k, 2));
    at(s, k, 3) = r.p; at(s, k, 4) = r.q; at(s, k, 5) = r.rho; at(s, k, 6) = r.dv; at(s, k, 7) = r.ds;
    at(s, k, 8) = r.region; at(s, k, 9) = r.iterations;
    if (r.iterations < 0) ++failed;
  }
  return failed;
}

// one point's update with substeps 1, 2, 4, ... from nsubStart (dpc.py stress_update); the number
// of substeps used, or -1
int updatePoint(const Material &m, const double sig0[6], double rho0, const double de[6], int nsubStart,
                double sig[6], double &rho, Result &ret, double &ptr, double &qtr, bool exact = false) {
  for (int nsub = std::max(nsubStart, 1); nsub <= (exact ? std::max(nsubStart, 1) : m.maxSub); nsub *= 2) {
    double sub[6];
    for (int i = 0; i < 6; ++i) { sig[i] = sig0[i]; sub[i] = de[i] / nsub; }
    rho = rho0;
    bool ok = true;
    for (int j = 0; j < nsub && ok; ++j) ok = updateOnce(m, sig, sub, rho, ret, ptr, qtr);
    if (ok) return nsub;
  }
  return -1;
}

// the update of row k of the state matrix in place (columns as dpcStressUpdate); the substeps used,
// or -1 (column 18 = -1, the rest of the row unchanged)
int updateRow(const Material &m, KNM<double> &s, long k, int nsubStart, bool exact) {
  double sig0[6], de[6], sig[6], rho, ptr = 0, qtr = 0;
  for (int i = 0; i < 6; ++i) { sig0[i] = at(s, k, i); de[i] = at(s, k, 7 + i); }
  Result ret;
  int nsub = updatePoint(m, sig0, at(s, k, 6), de, nsubStart, sig, rho, ret, ptr, qtr, exact);
  if (nsub < 0) { at(s, k, 18) = -1; return -1; }
  Params P = params(m, rho);
  for (int i = 0; i < 6; ++i) at(s, k, i) = sig[i];
  at(s, k, 6) = rho; at(s, k, 13) = ret.region; at(s, k, 14) = ptr; at(s, k, 15) = qtr;
  at(s, k, 16) = P.K; at(s, k, 17) = P.G; at(s, k, 18) = nsub;
  return nsub;
}

// substepping as dpc.py stress_update: 1, 2, 4, ... maxSub equal substeps until all converge
long dpcStressUpdate(KNM<double> *const &S, KN<double> *const &M) {
  Material m = readMaterial(*M);
  KNM<double> &s = *S;
  if (s.M() < 19) ExecError("dpcStressUpdate: the state matrix needs 19 columns");
  long failed = 0;
  for (long k = 0; k < s.N(); ++k)
    if (updateRow(m, s, k, 1, false) < 0) ++failed;
  return failed;
}

// The update of dpcStressUpdate plus its tangent d sigma_i / d de_j by forward differences of the
// whole (substepped) update, for the Newton iteration of the roll FEM. T has one row per point and
// either 9 columns (plane strain: i, j over [xx, yy, xy], T(k, 3 i + j)) or 36 (T(k, 6 i + j)).
// Column 18 is also an input here: the fewest substeps to use (>= 1), or minus the exact number
// (the point fails rather than use more). Substepping changes the
// backward-Euler path, so the update jumps where a point's substep count changes; a Newton
// iteration that keeps each point's count from its first evaluation (non-decreasing) sees a
// smooth update. The perturbation of component j is tangentStep * max(|de|_max, p_b(rho) / K(rho)): the strain of
// the elastic range sets the floor, so that the perturbation stays far above the return's own
// tolerance (returnTol p_b) for points whose increment is tiny. Returns the failed points.
long dpcStressTangent(KNM<double> *const &S, KN<double> *const &M, KNM<double> *const &Tm) {
  Material m = readMaterial(*M);
  KNM<double> &s = *S, &T = *Tm;
  if (s.M() < 19) ExecError("dpcStressTangent: the state matrix needs 19 columns");
  if (T.N() != s.N() || (T.M() != 9 && T.M() != 36))
    ExecError("dpcStressTangent: the tangent matrix needs one row per point and 9 or 36 columns");
  const int planeComp[3] = {0, 1, 3}, fullComp[6] = {0, 1, 2, 3, 4, 5};
  const int nc = T.M() == 9 ? 3 : 6;
  const int *comp = nc == 3 ? planeComp : fullComp;
  const double tangentStep = 1e-5;
  long failed = 0;
  for (long k = 0; k < s.N(); ++k) {
    double sig0[6], de[6], sig[6], rho0 = at(s, k, 6);
    for (int i = 0; i < 6; ++i) { sig0[i] = at(s, k, i); de[i] = at(s, k, 7 + i); }
    const double nsubIn = at(s, k, 18);
    int nsub = updateRow(m, s, k, std::max(1, int(std::abs(nsubIn))), nsubIn < 0);
    if (nsub < 0) { ++failed; continue; }
    for (int i = 0; i < 6; ++i) sig[i] = at(s, k, i);
    Params P0 = params(m, rho0);
    double demax = 0;
    for (int i = 0; i < 6; ++i) demax = std::max(demax, std::abs(de[i]));
    double h = tangentStep * std::max(demax, P0.pb / P0.K);
    for (int b = 0; b < nc; ++b) {
      double dep[6], sigp[6], rhop, ptrp, qtrp;
      Result retp;
      for (int i = 0; i < 6; ++i) dep[i] = de[i];
      dep[comp[b]] += h;
      if (updatePoint(m, sig0, rho0, dep, nsub, sigp, rhop, retp, ptrp, qtrp) < 0) {
        for (int a = 0; a < nc; ++a) at(T, k, long(nc * a + b)) = 0.0;
        continue;
      }
      for (int a = 0; a < nc; ++a) at(T, k, long(nc * a + b)) = (sigp[comp[a]] - sig[comp[a]]) / h;
    }
  }
  return failed;
}

long dpcReturnClampCount() { return clampCount; }

}   // namespace

static void Load_Init() {
  Global.Add("dpcReturnPQ", "(", new OneOperator2_<long, KNM<double> *, KN<double> *>(dpcReturnPQ));
  Global.Add("dpcStressUpdate", "(", new OneOperator2_<long, KNM<double> *, KN<double> *>(dpcStressUpdate));
  Global.Add("dpcStressTangent", "(", new OneOperator3_<long, KNM<double> *, KN<double> *, KNM<double> *>(dpcStressTangent));
  Global.Add("dpcReturnClampCount", "(", new OneOperator0<long>(dpcReturnClampCount));
}

LOADFUNC(Load_Init)
