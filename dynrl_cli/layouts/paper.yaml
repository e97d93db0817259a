# Our reconstruction of the paper's Fig. 1 (the figure is not in our copy).
# Units: millimetres; origin bottom-left, x right, y up.
# Outer walls are implied by the room size.
name: paper
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [450.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
# Fixed internal walls, each [[x1, y1], [x2, y2]]. The default room has none
# besides the changing wall.
walls: []
# The changing wall: a segment from fixed_end to free_end; during the change its
# free end moves linearly to final_free_end (x = 500 closes the right-hand gap).
changing_wall:
  fixed_end: [100.0, 250.0]
  free_end: [350.0, 250.0]
  final_free_end: [500.0, 250.0]
# Where the goal area moves for `change.kind: goal` (a change of the reward function):
# the top-left corner.
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
