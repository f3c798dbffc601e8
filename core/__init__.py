"""The foundation layer: conventions and tools every stage may import; it imports no stage.

Modules: :mod:`.camera` (pinhole camera, pose conventions, projection / unprojection / rays, numpy),
:mod:`.camera_torch` (the same maths on torch tensors), :mod:`.rotations` (rotation conversions),
:mod:`.raycast` (one Open3D ray-casting wrapper), :mod:`.io` (atomic writes, JSON, PNG, NPY),
:mod:`.lock` (one writer per output folder), :mod:`.ply` (PLY meshes and point clouds), :mod:`.config` (dataclass
configs, ``--set`` overrides, CLI options).
"""
