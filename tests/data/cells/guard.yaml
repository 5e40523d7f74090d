# tests/data/cells/guard_new.scene as a MoveIt PlanningScene (YAML): the same shapes and poses,
# written in both pose styles (lists and mappings) and both primitive type styles (names, numbers)
name: guard_cell
fixed_frame_transforms:
  - header: {frame_id: world}
    child_frame_id: table
    transform:
      translation: [0.2, -0.5, 0.0]
      rotation: [0, 0, 0, 1]
world:
  collision_objects:
    - id: guard
      header: {frame_id: world}
      pose:
        position: [0.6, 0, 0]
        orientation: [0, 0, 0.707107, 0.707107]
      primitives:
        - type: box
          dimensions: [0.04, 1.2, 1]
        - type: 1
          dimensions: [0.04, 0.6, 0.2]
      primitive_poses:
        - position: [0, 0, 0.5]
          orientation: [0, 0, 0, 1]
        - position: {x: 0.3, y: 0, z: 1.1}
          orientation: {x: 0, y: 0, z: 0, w: 1}
    - id: post
      header: {frame_id: table}
      primitives:
        - type: cylinder
          dimensions: [1, 0.05]
      primitive_poses:
        - position: [0, 0, 0.5]
    - id: ball
      primitives:
        - type: SPHERE
          dimensions: [0.1]
      primitive_poses:
        - position: [0.4, 0.4, 0.3]
          orientation: [0, 0, 0, 1]
