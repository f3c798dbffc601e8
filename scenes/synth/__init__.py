"""Procedural indoor rooms written in Replica's on-disk format (the project's built-in default data).

Typical use::

    from viewseg.scenes.synth import generate_scene, generate_dataset
    scene = generate_scene(seed=0, index=3)            # in memory: ReplicaScene
    generate_dataset("outputs/synth", num_scenes=10)   # folders + scenes.json (also: ``viewseg-synth``)

Modules, in pipeline order: :mod:`.room` (footprints, shell, openings) -> :mod:`.layout` (collision-free
placement) with :mod:`.programs` (what goes in each room type) choosing from :mod:`.furniture` and
:mod:`.objects` (builders) -> :mod:`.primitives` (quad meshes) -> :mod:`.texture` / :mod:`.materials`
(procedural colour) -> :mod:`.shading` (baked light) -> :mod:`.generate` (assembly into a ReplicaScene, writing).
"""

from .generate import (
    DEFAULT_CELL,
    ROOM_TYPES,
    ScenePlan,
    SceneRecord,
    build_scene,
    choose_cell,
    count_faces,
    generate_dataset,
    generate_scene,
    plan_scene,
    room_type_for,
)

__all__ = [
    "DEFAULT_CELL",
    "ROOM_TYPES",
    "ScenePlan",
    "SceneRecord",
    "build_scene",
    "choose_cell",
    "count_faces",
    "generate_dataset",
    "generate_scene",
    "plan_scene",
    "room_type_for",
]
