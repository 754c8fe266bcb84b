"""Suite-wide pytest hooks.

``make test`` runs the files on several workers (pytest-xdist, ``--dist loadfile
--no-loadscope-reorder``), which hand out whole files in collection order; a long file handed out
last keeps one worker busy while the others idle (by default xdist orders files by their number of
tests, which put the ci chain, 4 tests and ~4.5 min, last). The files with the longest real-tool runs are therefore collected first (measured with
``--durations``), the rest in their usual order.
"""
SLOW_FIRST = (
    "test_chain_ci.py",          # two DEM runs and their FEMs
    "test_fem3d_dpc.py",         # the 3-D elastoplastic lobe: ~330 s of one worker
    "test_fem2d_steady.py",
    "test_fem3d_periodic.py",
    "test_fem3d_ci.py",
    "test_fem2d_periodic.py",
    "test_dem.py",
    "test_faults.py",
    "test_fem3d_uniform.py",
    "test_crosscheck_rule.py",
    "test_fem2d_dpc.py",
    "test_reproducible.py",
    "test_bad_inputs.py",
    "test_fem_stress.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(SLOW_FIRST)))   # stable: the rest keep their order
