"""The scene's messages as the SDK's typed Foxglove messages (no ROS).

:mod:`sphere_viz.scene` describes the ball, its frame and the floor in the JSON form of
Foxglove's well-known schemas (plain dicts, which the pure tests read); this module turns those
dicts into ``foxglove.messages`` objects for the SDK's typed channels
(``FrameTransformChannel``, ``SceneUpdateChannel``), which carry them protobuf encoded with the
schema the SDK ships. Only the fields the scene uses are converted; a dict with a primitive
kind the scene does not draw raises ``KeyError`` (a programming error, not an input).
"""

from __future__ import annotations

from typing import Any, Callable

from foxglove import messages as fm
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel

from sphere_viz import scene

Dict = dict[str, Any]

#: the enums by number (the SDK's enum types do not construct from a value)
LINE_TYPES = {int(t): t for t in (
    fm.LinePrimitiveLineType.LineStrip, fm.LinePrimitiveLineType.LineLoop,
    fm.LinePrimitiveLineType.LineList)}
DELETION_TYPES = {int(t): t for t in (
    fm.SceneEntityDeletionType.MatchingId, fm.SceneEntityDeletionType.All)}


def timestamp(d: Dict) -> fm.Timestamp:
    return fm.Timestamp(d['sec'], d['nsec'])


def vector3(d: Dict) -> fm.Vector3:
    return fm.Vector3(x=d['x'], y=d['y'], z=d['z'])


def point3(d: Dict) -> fm.Point3:
    return fm.Point3(x=d['x'], y=d['y'], z=d['z'])


def quaternion(d: Dict) -> fm.Quaternion:
    return fm.Quaternion(x=d['x'], y=d['y'], z=d['z'], w=d['w'])


def color(d: Dict) -> fm.Color:
    return fm.Color(r=d['r'], g=d['g'], b=d['b'], a=d['a'])


def pose(d: Dict) -> fm.Pose:
    return fm.Pose(position=vector3(d['position']), orientation=quaternion(d['orientation']))


def line(d: Dict) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=LINE_TYPES[d['type']], pose=pose(d['pose']),
                            thickness=d['thickness'], scale_invariant=d['scale_invariant'],
                            points=[point3(p) for p in d['points']], color=color(d['color']),
                            colors=[color(c) for c in d['colors']], indices=list(d['indices']))


def arrow(d: Dict) -> fm.ArrowPrimitive:
    return fm.ArrowPrimitive(pose=pose(d['pose']), shaft_length=d['shaft_length'],
                             shaft_diameter=d['shaft_diameter'], head_length=d['head_length'],
                             head_diameter=d['head_diameter'], color=color(d['color']))


def cube(d: Dict) -> fm.CubePrimitive:
    return fm.CubePrimitive(pose=pose(d['pose']), size=vector3(d['size']),
                            color=color(d['color']))


def sphere(d: Dict) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=pose(d['pose']), size=vector3(d['size']),
                              color=color(d['color']))


#: primitive list of a SceneEntity -> how one of its items converts
PRIMITIVES: dict[str, Callable[[Dict], Any]] = {
    'arrows': arrow, 'cubes': cube, 'spheres': sphere, 'lines': line}


def entity(d: Dict) -> fm.SceneEntity:
    kinds = {kind: [PRIMITIVES[kind](p) for p in items]
             for kind, items in d.items() if kind in scene.PRIMITIVE_KINDS and items}
    lifetime = d['lifetime']
    return fm.SceneEntity(timestamp=timestamp(d['timestamp']), frame_id=d['frame_id'],
                          id=d['id'], lifetime=fm.Duration(lifetime['sec'], lifetime['nsec']),
                          frame_locked=d['frame_locked'], **kinds)


def deletion(d: Dict) -> fm.SceneEntityDeletion:
    return fm.SceneEntityDeletion(timestamp=timestamp(d['timestamp']),
                                  type=DELETION_TYPES[d['type']], id=d['id'])


def scene_update(d: Dict) -> fm.SceneUpdate:
    """foxglove.SceneUpdate of the scene's dict form."""
    return fm.SceneUpdate(deletions=[deletion(x) for x in d['deletions']],
                          entities=[entity(e) for e in d['entities']])


def frame_transform(d: Dict) -> fm.FrameTransform:
    """foxglove.FrameTransform of the scene's dict form."""
    return fm.FrameTransform(timestamp=timestamp(d['timestamp']),
                             parent_frame_id=d['parent_frame_id'],
                             child_frame_id=d['child_frame_id'],
                             translation=vector3(d['translation']),
                             rotation=quaternion(d['rotation']))


#: scene topic -> (the SDK's typed channel, conversion of the scene's dict to its message)
TYPED: dict[str, tuple[type, Callable[[Dict], Any]]] = {
    scene.TRANSFORM_TOPIC: (FrameTransformChannel, frame_transform),
    scene.BALL_TOPIC: (SceneUpdateChannel, scene_update),
    scene.FLOOR_TOPIC: (SceneUpdateChannel, scene_update),
}
