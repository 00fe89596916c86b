"""JSON schemas of the bridge's own channels (pure).

The scene channels carry Foxglove's well-known types by name (``foxglove.FrameTransform``,
``foxglove.SceneUpdate``), which is what the app's 3D panel looks for; the schemas here describe
their JSON form (times as {sec, nsec}, quaternions as {x, y, z, w}) for the app's topic-path
completion. The plot channels have schemas of their own.
"""

from __future__ import annotations

from typing import Any

from sphere_viz import scene

NUMBER = {'type': 'number'}
NULLABLE = {'type': ['number', 'null']}
NUMBERS = {'type': 'array', 'items': NUMBER}


def _object(title: str, **properties: Any) -> dict[str, Any]:
    return {'title': title, 'type': 'object', 'properties': properties}


TIME = _object('time', sec={'type': 'integer'}, nsec={'type': 'integer'})
VECTOR3 = _object('foxglove.Vector3', x=NUMBER, y=NUMBER, z=NUMBER)
QUATERNION = _object('foxglove.Quaternion', x=NUMBER, y=NUMBER, z=NUMBER, w=NUMBER)
POSE = _object('foxglove.Pose', position=VECTOR3, orientation=QUATERNION)
COLOR = _object('foxglove.Color', r=NUMBER, g=NUMBER, b=NUMBER, a=NUMBER)
PRIMITIVE = {'type': 'array', 'items': {'type': 'object'}}

FRAME_TRANSFORM = _object('foxglove.FrameTransform', timestamp=TIME,
                          parent_frame_id={'type': 'string'},
                          child_frame_id={'type': 'string'}, translation=VECTOR3,
                          rotation=QUATERNION)
SCENE_ENTITY = _object('foxglove.SceneEntity', timestamp=TIME, frame_id={'type': 'string'},
                       id={'type': 'string'}, lifetime=TIME, frame_locked={'type': 'boolean'},
                       metadata=PRIMITIVE, arrows=PRIMITIVE, cubes=PRIMITIVE, spheres=PRIMITIVE,
                       cylinders=PRIMITIVE, lines=PRIMITIVE, triangles=PRIMITIVE,
                       texts=PRIMITIVE, models=PRIMITIVE)
SCENE_UPDATE = _object('foxglove.SceneUpdate', deletions=PRIMITIVE,
                       entities={'type': 'array', 'items': SCENE_ENTITY})
TRACKING = _object('sphere_viz.Tracking', timestamp=TIME, error=NULLABLE, cross_track=NULLABLE,
                   distance_to_goal=NULLABLE)
ROTORS = _object('sphere_viz.Rotors', timestamp=TIME, speed=NUMBERS, fraction_of_limit=NUMBERS,
                 speed_limit=NUMBER, negative_speed_limit=NUMBER, voltage=NUMBERS,
                 voltage_limit=NUMBER, negative_voltage_limit=NUMBER)

#: topic -> (schema name, JSON schema) of every channel the bridge makes itself
DERIVED: dict[str, tuple[str, dict[str, Any]]] = {
    scene.TRANSFORM_TOPIC: ('foxglove.FrameTransform', FRAME_TRANSFORM),
    scene.BALL_TOPIC: ('foxglove.SceneUpdate', SCENE_UPDATE),
    scene.FLOOR_TOPIC: ('foxglove.SceneUpdate', SCENE_UPDATE),
    scene.TRACKING_TOPIC: ('sphere_viz.Tracking', TRACKING),
    scene.ROTORS_TOPIC: ('sphere_viz.Rotors', ROTORS),
}
