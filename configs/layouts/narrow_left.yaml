# Fidelity-study variant of Fig. 1: as paper.yaml, but the detour gap on the left is
# narrow (75 mm for a 50 mm disc) and the right-hand gap is 100 mm. The changing wall
# is longer from the start, so it closes the learned route sooner into the change.
name: narrow_left
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [450.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
walls: []
changing_wall:
  fixed_end: [75.0, 250.0]
  free_end: [400.0, 250.0]
  final_free_end: [500.0, 250.0]
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
