# A room where the change is gradual for the disc (beyond the paper): the start is
# bottom-left, the goal top-right, and a wall at y = 375 lies across the diagonal. Its
# free end moves right from x = 300 to the right wall; the shortest route round it
# bends more and more (532 mm before, 590 mm just before the right-hand gap closes,
# which for a disc of radius 25 mm happens at x = 450), then takes the left-hand gap
# (x < 200): 629 mm. A short detour that grows steadily, so Q-learning can re-converge.
# Units: millimetres; origin bottom-left, x right, y up.
name: gradual
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [50.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
walls: []
changing_wall:
  fixed_end: [200.0, 375.0]
  free_end: [300.0, 375.0]
  final_free_end: [500.0, 375.0]
# for `change.kind: goal`: the top-left corner
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
