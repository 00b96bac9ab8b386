# An outdoor "forest": 35 tree trunks (0.15-0.45 m radius) at least 2.8 m
# apart edge to edge, as in the paper's outdoor tests in cluttered terrain.
format: arcnav.map
version: 1
name: forest
description: >
  A 30 x 20 m clearing with 35 trunks, drawn once by dart throwing
  (numpy default_rng(7), 2.8 m minimum gap between trunks, 3 m kept clear
  around start and goal). The straight line is blocked: the robot weaves
  between trunks with left and right arcs.
bounds: [0.0, 0.0, 30.0, 20.0]
resolution_m: 0.05
obstacles:
  circles:
    - {centre: [1.15, 15.78], radius_m: 0.39}
    - {centre: [1.85, 1.36], radius_m: 0.23}
    - {centre: [2.42, 4.83], radius_m: 0.42}
    - {centre: [4.36, 8.14], radius_m: 0.16}
    - {centre: [4.44, 18.41], radius_m: 0.35}
    - {centre: [5.49, 12.03], radius_m: 0.16}
    - {centre: [5.52, 1.48], radius_m: 0.35}
    - {centre: [7.31, 6.40], radius_m: 0.41}
    - {centre: [8.03, 15.51], radius_m: 0.35}
    - {centre: [9.83, 11.80], radius_m: 0.17}
    - {centre: [10.31, 4.46], radius_m: 0.29}
    - {centre: [10.32, 8.17], radius_m: 0.21}
    - {centre: [11.35, 1.07], radius_m: 0.40}
    - {centre: [11.62, 18.62], radius_m: 0.33}
    - {centre: [12.99, 10.43], radius_m: 0.41}
    - {centre: [13.52, 13.83], radius_m: 0.16}
    - {centre: [14.10, 6.45], radius_m: 0.23}
    - {centre: [14.51, 3.00], radius_m: 0.18}
    - {centre: [14.93, 17.47], radius_m: 0.16}
    - {centre: [17.26, 8.68], radius_m: 0.41}
    - {centre: [17.75, 2.07], radius_m: 0.27}
    - {centre: [17.94, 12.48], radius_m: 0.35}
    - {centre: [18.50, 17.15], radius_m: 0.38}
    - {centre: [19.42, 5.30], radius_m: 0.21}
    - {centre: [21.15, 9.19], radius_m: 0.17}
    - {centre: [21.77, 2.65], radius_m: 0.31}
    - {centre: [22.22, 13.98], radius_m: 0.28}
    - {centre: [22.62, 5.96], radius_m: 0.21}
    - {centre: [24.66, 18.01], radius_m: 0.42}
    - {centre: [25.47, 12.92], radius_m: 0.19}
    - {centre: [25.75, 7.76], radius_m: 0.36}
    - {centre: [26.46, 3.72], radius_m: 0.43}
    - {centre: [27.88, 16.37], radius_m: 0.17}
    - {centre: [28.85, 6.31], radius_m: 0.24}
    - {centre: [28.87, 13.25], radius_m: 0.27}
scenario:
  start: [2.0, 10.0, 0.0]
  goal: [28.0, 10.0, 0.0]
  goal_tolerance: {xy_m: 0.5, theta_deg: 45}
