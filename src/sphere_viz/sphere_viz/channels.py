"""JSON schemas of the bridge's plot channels (pure).

The scene's channels are the SDK's typed channels (:data:`sphere_viz.typed.TYPED`), whose
schemas the SDK ships; the two plot channels carry types of this project, described here as
JSON schemas for the app's topic-path completion (times as {sec, nsec}).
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
TRACKING = _object('sphere_viz.Tracking', timestamp=TIME, error=NULLABLE, cross_track=NULLABLE,
                   distance_to_goal=NULLABLE)
ROTORS = _object('sphere_viz.Rotors', timestamp=TIME, speed=NUMBERS, fraction_of_limit=NUMBERS,
                 speed_limit=NUMBER, negative_speed_limit=NUMBER, voltage=NUMBERS,
                 voltage_limit=NUMBER, negative_voltage_limit=NUMBER)

#: topic -> (schema name, JSON schema) of the plot channels the bridge makes itself
PLOTS: dict[str, tuple[str, dict[str, Any]]] = {
    scene.TRACKING_TOPIC: ('sphere_viz.Tracking', TRACKING),
    scene.ROTORS_TOPIC: ('sphere_viz.Rotors', ROTORS),
}
