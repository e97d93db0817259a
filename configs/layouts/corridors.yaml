# Fidelity-study variant of Fig. 1: two fixed internal walls make three horizontal
# bands; the changing wall is the middle one. Before the change the route runs up the
# right side; after it, the agent must zig-zag through the left gap and back.
name: corridors
room: {width: 500.0, height: 500.0}
grid: {nx: 20, ny: 20}
start: [450.0, 50.0]
goal: {x_min: 425.0, y_min: 425.0, x_max: 500.0, y_max: 500.0}
walls:
  - [[0.0, 375.0], [350.0, 375.0]]
changing_wall:
  fixed_end: [100.0, 250.0]
  free_end: [350.0, 250.0]
  final_free_end: [500.0, 250.0]
goal_after: {x_min: 0.0, y_min: 425.0, x_max: 75.0, y_max: 500.0}
