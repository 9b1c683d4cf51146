# The scene example of docs/guide.md (the Alpha 5 arm on a bench with a pipe and a buoy).
name: bench
version: 1
robot_pose: {xyz: [0.0, 0.0, 0.5], rpy: [0.0, 0.0, 0.0]}   # arm base 0.5 m above the floor
obstacles:
  - name: floor
    type: box
    size: [2.0, 2.0, 0.1]
    pose: {xyz: [0.0, 0.0, -0.05]}
  - name: pipe                       # horizontal, along y: local z turned onto y by roll pi/2
    type: cylinder
    radius: 0.03
    length: 1.0
    pose: {xyz: [0.35, 0.0, 0.45], rpy: [1.5707963267948966, 0.0, 0.0]}
  - name: buoy                       # between home and the goal used below: the straight motion hits it
    type: sphere
    radius: 0.035
    pose: {xyz: [0.14, -0.08, 0.62]}
