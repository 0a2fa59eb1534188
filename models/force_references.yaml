# Derived by `safegrip calibrate force-reference`: simulated bench, 3 plug + 3 unplug per connector,
# the smallest constant grip that succeeds (bisection), FSR-measured (diagrams/force_reference_bench.py).
entries:
- label: fc_connector
  force: 2.379228993061795
  note: mean of 6 trial(s), sd 0.0368 N
- label: sc_connector
  force: 3.6171416737337165
  note: mean of 6 trial(s), sd 0.217 N
- label: lc_connector
  force: 3.4574900941116566
  note: mean of 6 trial(s), sd 0.23 N
