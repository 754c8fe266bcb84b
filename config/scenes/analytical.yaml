# Scene `analytical`: Johanson's rolling theory answers in seconds; no DEM, no FEM (docs/method.md §8).
# The feed is the uniform axial inlet velocity the FEM would get; its mass balance at the gap sets
# the ribbon density, the DPC die-compaction curve of fem.material sets K and the peak pressure.
scene: analytical
feed:
  source: uniform
  # m/s. DECISION: chosen so that the mass balance gives a ribbon (in-gap) relative density of
  # about 0.59 (typical MCC ribbons: 0.5-0.7) with the 6 x 6 cm inlet at relative density 0.3
  # feeding 3.8 cm wide rolls at 6 rpm and a 0.2 cm gap: rho_gap = 0.3 v w^2 / (S W pi D N_R).
  # The 0.5-1.5 cm/s of Mazor Fig. 8 would need rho_gap = 2.3-6.8 at the tapped inlet density.
  uniform_velocity: 0.0013
compaction:
  model: johanson
