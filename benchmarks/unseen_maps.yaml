# Maps the planner was not tuned on (benchmarks/bench_unseen.py; issue 22, "Goals").
#
# The files are NOT in this repository: fetch them into the maps directory (default /work/bench-maps) as
# <maps-dir>/<owner>_<repo>/<path> (`python benchmarks/bench_unseen.py --fetch-help` prints the commands,
# benchmarks/fetch_unseen_maps.md says more); the benchmark checks every sha256 before it uses a file.
# None of these maps is in ../shared/maps-real/ (the tests' maps: Berlin_0_256, Denver_1_256, Nav2's
# warehouse and tb3_sandbox).
#
# The robot: robophysical, bulk body 1.2 m x 0.1 m, legs' span about 0.41 m, one cycle's swept body about
# 0.64 m wide; minimum turning radius 0.62 m (shipped calibrated library) or 2.4 m (GM-built library).
# Moving AI grids have no cell size: each entry's resolution_m is chosen so that its narrowest passages
# (streets, maze corridors, room doors) are at least 1 m wide, and says why in resolution_note.
#
# held_out: true marks about a third of the maps that nobody looks at while tuning the planner; run them
# with --held-out only at the end (the default runs all).
format: arcnav.unseen-maps
version: 1
maps:
  # -- Moving AI street maps (Moving AI Lab 2D grid benchmark, as redistributed by bench-mr)
  - name: Boston_2_512
    family: street
    kind: movingai
    repo: robot-motion/bench-mr
    commit: c10ef1c81afe80ad1f4f3a2cc4369dd6ef7bf844
    files:
      - {path: bin/moving_ai_scenarios/Boston_2_512.map, sha256: e9424fe34d194861252477223c51b6e8aa8c61664f7edc8feb8c57738438dc54}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); bench-mr repository MIT"
    resolution_m: 0.5
    resolution_note: "as the existing Berlin/Denver benchmark: streets of 5-20 cells are 2.5-10 m"
    crop: [128, 128, 256, 256]   # the centre 128 x 128 m (a 256 m map coarsens the distance field past 0.1 m)
    held_out: false
  - name: NewYork_1_512
    family: street
    kind: movingai
    repo: robot-motion/bench-mr
    commit: c10ef1c81afe80ad1f4f3a2cc4369dd6ef7bf844
    files:
      - {path: bin/moving_ai_scenarios/NewYork_1_512.map, sha256: eaa54946a48e8bcba6193559c4edaf08cc1adbe89bc9d2ac140e76db4ec2c62c}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); bench-mr repository MIT"
    resolution_m: 0.5
    resolution_note: "as Berlin/Denver: the narrowest streets (about 4 cells) are 2 m"
    crop: [128, 128, 256, 256]
    held_out: false
  - name: Boston_1_1024
    family: street
    kind: movingai
    repo: robot-motion/bench-mr
    commit: c10ef1c81afe80ad1f4f3a2cc4369dd6ef7bf844
    files:
      - {path: bin/moving_ai_scenarios/Boston_1_1024.map, sha256: c86c975f0cbc7cfdaa0e7817be1338332690721260e9e702570388f7d1016a95}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); bench-mr repository MIT"
    resolution_m: 0.5
    resolution_note: "as Berlin/Denver (the 1024 map has the same street widths in cells)"
    crop: [384, 384, 256, 256]
    held_out: true
  # -- Moving AI mazes (hog2, the Moving AI Lab's own code and maps)
  - name: maze512-32-0
    family: maze
    kind: movingai
    repo: nathansttt/hog2
    commit: 70842df4bb970ebba86c2c252c7fe7f7212fe909
    files:
      - {path: maps/mazes/maze512-32-0.map, sha256: b25a0b21f0366e973b603ab700e24de99570c0f8a2c61a78c44a0807057b37fc}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); hog2 repository MIT"
    resolution_m: 0.1
    resolution_note: "corridors 32 cells = 3.2 m wide (a bit over the GM library's 2.4 m turning radius), walls 0.1 m; 51 m square"
    held_out: false
  - name: maze512-16-0
    family: maze
    kind: movingai
    repo: nathansttt/hog2
    commit: 70842df4bb970ebba86c2c252c7fe7f7212fe909
    files:
      - {path: maps/mazes/maze512-16-0.map, sha256: 7fd1b43f296738c093cbd5f589b1414fbb8cc35f7d7462fd188c21fa3f99aac3}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); hog2 repository MIT"
    resolution_m: 0.2
    resolution_note: "corridors 16 cells = 3.2 m wide, walls 0.2 m; 102 m square"
    held_out: false
  - name: maze512-32-3
    family: maze
    kind: movingai
    repo: nathansttt/hog2
    commit: 70842df4bb970ebba86c2c252c7fe7f7212fe909
    files:
      - {path: maps/mazes/maze512-32-3.map, sha256: ab0efc32c9407eb3f241aad49fa11596f8af360275e7f816f220bd806d8f6f08}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); hog2 repository MIT"
    resolution_m: 0.1
    resolution_note: "corridors 3.2 m, as maze512-32-0"
    held_out: true
  # -- Moving AI rooms: square rooms in a grid, 1-cell walls, 1-cell doors
  - name: 8room_000
    family: room
    kind: movingai
    repo: nathansttt/hog2
    commit: 70842df4bb970ebba86c2c252c7fe7f7212fe909
    files:
      - {path: maps/rooms/8room_000.map, sha256: a4bb11d357f47295a07f2f57cd40fca4853fbe87dd476b9a53e3430739e07b99}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); hog2 repository MIT"
    resolution_m: 1.0
    resolution_note: "doors are one cell: 1.0 m doors (the swept body is 0.64 m wide), 7 m rooms, 1 m walls"
    crop: [224, 224, 64, 64]     # 64 x 64 m, 8 x 8 rooms (the whole map would be 512 m)
    held_out: false
  - name: 32room_000
    family: room
    kind: movingai
    repo: nathansttt/hog2
    commit: 70842df4bb970ebba86c2c252c7fe7f7212fe909
    files:
      - {path: maps/rooms/32room_000.map, sha256: 57fe06dadf5caa09c45e823521fc548398a1ebcc1c7dd89ffcee049146b88db9}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); hog2 repository MIT"
    resolution_m: 1.0
    resolution_note: "1.0 m doors, 31 m halls"
    crop: [192, 192, 128, 128]   # 128 x 128 m, 4 x 4 halls
    held_out: false
  - name: 16room_000
    family: room
    kind: movingai
    repo: nathansttt/hog2
    commit: 70842df4bb970ebba86c2c252c7fe7f7212fe909
    files:
      - {path: maps/rooms/16room_000.map, sha256: efe1156993b2b96df1b23ce4f0f89d4c66b77051d9484efefa93899b141458af}
    licence: "map data ODC-By 1.0 (Moving AI Lab, N. Sturtevant: attribution); hog2 repository MIT"
    resolution_m: 1.0
    resolution_note: "1.0 m doors, 15 m rooms"
    crop: [208, 208, 96, 96]     # 96 x 96 m, 6 x 6 rooms
    held_out: true
  # -- real ROS SLAM maps (map_server YAML + image)
  - name: nav2_depot
    family: ros-real
    kind: ros
    repo: ros-navigation/navigation2
    commit: a3a97043ee93d92fe8d70ec56d183933169beb1c
    files:
      - {path: nav2_bringup/maps/depot.yaml, sha256: fc724e706bfb453a5c4bf513644f754130be27b618e59d75293ead1b7e129bf6}
      - {path: nav2_bringup/maps/depot.pgm, sha256: 71bbac79cfc2f5db89095182bfa86b29d96b07d4ed3b7726e513ed57afffc851}
    licence: "Apache-2.0 (navigation2's LICENSE)"
    resolution_m: 0.05
    resolution_note: "the map's own (depot.yaml); 30 x 15 m"
    held_out: false
  - name: aws_small_house
    family: ros-real
    kind: ros
    repo: aws-robotics/aws-robomaker-small-house-world
    commit: dd44be6205b2e6577bf641300dacc1699cb2ca81
    files:
      - {path: maps/turtlebot3_waffle_pi/map.yaml, sha256: 1afd338e3d95a22c83ff05e78f0dd5f4f778efa4f64611c1600961f4d503aaed}
      - {path: maps/turtlebot3_waffle_pi/map.pgm, sha256: 4406c72e26c2ef743c8976406495bebc975327f3e322b57c8344f9076a2fe41c}
    licence: "MIT-0 (the repository's LICENSE: MIT without the attribution clause)"
    resolution_m: 0.05
    resolution_note: "the map's own; 25 x 25 m"
    held_out: false
  - name: aws_small_warehouse
    family: ros-real
    kind: ros
    repo: aws-robotics/aws-robomaker-small-warehouse-world
    commit: 3c23a698bf0b4e366ddf8b084af507c519bd3483
    files:
      - {path: maps/002/map.yaml, sha256: 22f4a23efac1490a215babf5a204bce4b95ef76d13c506b58d4ef452bc5a80c9}
      - {path: maps/002/map.pgm, sha256: d512370ff571562e11b80fa1f55264836a0cc9c3a8cfd16bbd92d2b8f67a4827}
    licence: "MIT-0 (the repository's LICENSE)"
    resolution_m: 0.02
    resolution_note: "the map's own; 31 x 30 m"
    held_out: false
  - name: aws_bookstore
    family: ros-real
    kind: ros
    repo: aws-robotics/aws-robomaker-bookstore-world
    commit: ed542eb41809d5c5f1c67f32d4ba24e0e90886b3
    files:
      - {path: maps/turtlebot3_waffle_pi/map.yaml, sha256: 964566f958dbee800d2e9961cb438476218526f4363b5fe550b9ea962efe584b}
      - {path: maps/turtlebot3_waffle_pi/map.pgm, sha256: 33789315d0dcbfdb4a1677cc029f87df2cdbdab6cfbdfe52ec9c2f7a953f1481}
    licence: "MIT-0 (the repository's LICENSE)"
    resolution_m: 0.05
    resolution_note: "the map's own; 19 x 19 m"
    held_out: true
  - name: willow_garage
    family: ros-real
    kind: ros-image
    repo: ros-planning/navigation_tutorials
    commit: 115e46ec9e65d49756b5d2155326ad2c1694d1e6
    files:
      - {path: navigation_stage/stage_config/maps/willow-full-0.05.pgm, sha256: 8e8bf27511e14157f7dc36adc4105630a547a517f595bba546ca3db0f95dca42}
    licence: "BSD (navigation_stage/package.xml)"
    resolution_m: 0.05
    resolution_note: "0.05 m/px: the Stage world willow-pr2-5cm.world gives this 1165 x 945 bitmap a size of 58.25 x 47.25 m"
    ros_yaml: {resolution: 0.05, origin: [0.0, 0.0, 0.0], negate: 0, occupied_thresh: 0.65, free_thresh: 0.196, mode: trinary}
    held_out: true
  # -- generated (seeded; nothing to fetch)
  - name: forest_s1
    family: generated
    kind: generated
    generator: forest
    seed: 1
    size_m: [30.0, 20.0]
    licence: "generated (this repository)"
    resolution_m: 0.05
    resolution_note: "ROS-style 0.05 m/cell; trunks 0.1-0.35 m, rocks 0.3-1.2 m, 0.06 per m2"
    held_out: false
  - name: forest_s2
    family: generated
    kind: generated
    generator: forest
    seed: 2
    size_m: [30.0, 20.0]
    licence: "generated (this repository)"
    resolution_m: 0.05
    resolution_note: "as forest_s1"
    held_out: true
  - name: floor_s21
    family: generated
    kind: generated
    generator: floor
    seed: 21
    licence: "generated (this repository)"
    resolution_m: 0.05
    resolution_note: "arcnav.maps.floorplan.generate_floor(21, 4 x 3 rooms): doors 0.8-1.4 m"
    held_out: false
