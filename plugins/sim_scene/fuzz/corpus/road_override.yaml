# the override the issue reported as a hang (1e9 took 19 s, 1e12 never ended), on a small ground
#set ground.roads.0.points_m=[[-70,22],[1e9,22]];ground.m_per_px=0.05
ground:
  extent_m: [-30, -30, 30, 30]
  roads:
    - {points_m: [[-30, 22], [30, 22]], width_m: 7}
