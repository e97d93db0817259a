# The paper's Fig. 1 read with more than one fixed internal wall ("internal walls as
# shown in black"): the paper's changing wall, a fixed wall hanging from the top at
# x = 250 (as in two_walls.yaml) and a fixed wall rising from the bottom at x = 200
# to y = 170 (the disc passes over it in an 80 mm gap below the changing wall).
# Before the change the route up the right-hand gap meets neither; after it, the detour
# must pass over the lower wall, through the left-hand gap and under the upper wall:
# 376 mm before the change, 861 mm after (two_walls.yaml: 852 mm).
# Units: millimetres; origin bottom-left, x right, y up.
name: internal_walls
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [450.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
walls:
  - [[250.0, 500.0], [250.0, 330.0]]
  - [[200.0, 0.0], [200.0, 170.0]]
changing_wall:
  fixed_end: [100.0, 250.0]
  free_end: [350.0, 250.0]
  final_free_end: [500.0, 250.0]
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
