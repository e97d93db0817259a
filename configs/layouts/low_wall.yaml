# Fidelity-study variant of Fig. 1: the changing wall sits low (y = 150), close to the
# start, so the learned route is blocked near its beginning and the detour starts with a
# walk away from the goal.
name: low_wall
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [450.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
walls: []
changing_wall:
  fixed_end: [100.0, 150.0]
  free_end: [350.0, 150.0]
  final_free_end: [500.0, 150.0]
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
