# written by: python -m workflow_scripts.materials.calibrate tables
name: MCC Avicel PH-102 (Panos 2007 tables), representative for PH101
source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
  (7610be25)
notes: |
  Mazor et al. 2018 (Powder Technol. 337) took their PH101 calibration from their ref. [16]; its
  numbers could not be obtained here. Han et al. 2008 (Int. J. Solids Struct. 45, 3088-3106,
  "A modified Drucker-Prager Cap model for die compaction simulation of pharmaceutical powders")
  calibrated PH101, but their tabulated coefficients were not available either. This file therefore
  uses the best complete published MCC calibration found: Avicel PH-102 (same MCC chemistry, coarser
  grade), tabulated in Abaqus layout by Panos 2007 as published in the public repository
  taha-re/manuscript-data-density-dependent-friction-tableting (files c-dpc-table-P.txt,
  c-cap-table.txt, c-elastic-table.txt; copies in tests/fixtures/panos2007_ph102). Treat the numbers
  as representative of PH101, not as PH101 measurements.
  Functional forms are least-squares fits of those tables over the valid range (residuals per
  function below). The cap hardening table is p_b versus volumetric plastic strain with
  strain = ln(rho / 0.3), so p_b is a function of the plastic relative density. alpha = 0.01 is Mazor's
  value (the source table has alpha = 0). True density 1560 kg/m^3 is Mazor's (Table 2).
  Outside the valid range, material functions clamp the density with a warning (out_of_range: clamp);
  set out_of_range: refuse to make that an error.
  Regenerate: python -m workflow_scripts.materials.calibrate tables --out config/materials/mcc_ph101.yaml
data_tables: tests/fixtures/panos2007_ph102
cap_reference_density: 0.3
true_density: 1560.0
alpha: 0.01
relative_density_range:
- 0.3
- 0.93
out_of_range: clamp
functions:
  cohesion:
    form: exp_poly
    expression: cohesion = exp(sum_k c_k rho^k) [Pa]
    unit: Pa
    coefficients:
    - -7.269626167
    - 91.609284
    - -127.5745146
    - 61.71429908
    fit_max_relative_residual: 0.4847
    source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
      (7610be25)
    note: least-squares fit of 8 tabulated points, rho in [0.3, 0.93]
  friction_angle:
    form: poly
    expression: friction_angle = sum_k c_k rho^k [rad]
    unit: rad
    coefficients:
    - 0.5605962963
    - 1.930374486
    - -1.412088256
    fit_max_relative_residual: 0.0779
    source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
      (7610be25)
    note: least-squares fit of 8 tabulated points, rho in [0.3, 0.93]
  cap_eccentricity:
    form: poly
    expression: cap_eccentricity = sum_k c_k rho^k [-]
    unit: '-'
    coefficients:
    - -0.1159491427
    - 1.307951321
    - -0.1547646961
    fit_max_relative_residual: 0.2259
    source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
      (7610be25)
    note: least-squares fit of 8 tabulated points, rho in [0.3, 0.93]
  hydrostatic_yield:
    form: exp_poly
    expression: hydrostatic_yield = exp(sum_k c_k rho^k) [Pa]
    unit: Pa
    coefficients:
    - 2.126649722
    - 56.83789181
    - -75.56703061
    - 36.48502963
    fit_max_relative_residual: 0.098
    source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
      (7610be25)
    note: least-squares fit of 8 tabulated points, rho in [0.3, 0.93]
  youngs_modulus:
    form: exp_poly
    expression: youngs_modulus = exp(sum_k c_k rho^k) [Pa]
    unit: Pa
    coefficients:
    - 11.15251351
    - 29.33117568
    - -29.31642605
    - 12.01049323
    fit_max_relative_residual: 0.0242
    source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
      (7610be25)
    note: least-squares fit of 13 tabulated points, rho in [0.3, 0.93]
  poisson_ratio:
    form: poly
    expression: poisson_ratio = sum_k c_k rho^k [-]
    unit: '-'
    coefficients:
    - -0.01172978773
    - 0.03643442597
    - 0.1388977172
    - 0.1565450784
    fit_max_relative_residual: 0.0073
    source: Panos 2007, MCC Avicel PH-102 DPC tables as published in github.com/taha-re/manuscript-data-density-dependent-friction-tableting
      (7610be25)
    note: least-squares fit of 13 tabulated points, rho in [0.3, 0.93]
