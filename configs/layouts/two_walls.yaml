# Fidelity-study variant of Fig. 1: the paper's changing wall plus a fixed wall hanging
# from the top between the left gap and the goal, so the detour after the change must
# also go round it (a longer, two-turn route).
name: two_walls
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [450.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
walls:
  - [[250.0, 500.0], [250.0, 330.0]]
changing_wall:
  fixed_end: [100.0, 250.0]
  free_end: [350.0, 250.0]
  final_free_end: [500.0, 250.0]
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
