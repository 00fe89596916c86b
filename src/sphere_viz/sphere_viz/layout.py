"""The Foxglove layout of the live view, ``docs/foxglove_layout.json`` (pure).

The app's layout file (Layouts -> Import from file): panels by id in ``configById`` and their
arrangement in ``layout`` (a tree of splits). Left, the 3D panel on the bridge's scene (the ball
followed in ``base_link``, the floor grid in ``odom``); right, plots of the tracking error, the
rotor speeds against their limits and the voltages against theirs, the diagnostics summary and
the raw messages panel on ``/odom``. Rotor speeds and voltages are plotted from the ROS topics
(``/joint_states``, ``rotor_voltage_controller/commands``), so those plots work on a recorded bag
opened directly too; the limits and the tracking error come from the bridge.

    python -m sphere_viz.layout docs/foxglove_layout.json
"""

from __future__ import annotations

import json
from pathlib import Path
import sys
from typing import Any

from sphere_viz import scene

VOLTAGE_TOPIC = '/rotor_voltage_controller/commands'
JOINTS_TOPIC = '/joint_states'
ROTOR_COLOURS = ('#e05d5d', '#4fbf5f', '#5d7de0')
LIMIT_COLOUR = '#9a9a9a'


def _series(path: str, label: str, colour: str | None = None,
            dashed: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {'value': path, 'enabled': True, 'timestampMethod': 'receiveTime',
                           'label': label}
    if colour is not None:
        out['color'] = colour
    if dashed:
        out['lineSize'] = 1
    return out


def _plot(title: str, paths: list[dict[str, Any]], unit: str) -> dict[str, Any]:
    return {'foxglovePanelTitle': title, 'paths': paths, 'showXAxisLabels': True,
            'showYAxisLabels': True, 'showLegend': True, 'legendDisplay': 'floating',
            'showPlotValuesInLegend': True, 'isSynced': True, 'xAxisVal': 'timestamp',
            'sidebarDimension': 200, 'followingViewWidth': 20, 'yAxisLabel': unit}


def layout() -> dict[str, Any]:
    """Return the layout as the app imports it."""
    three_d = {
        'foxglovePanelTitle': 'Ball, plan and rotors',
        'cameraState': {'distance': 1.6, 'perspective': True, 'phi': 55.0, 'thetaOffset': 35.0,
                        'target': [0, 0, 0], 'targetOffset': [0, 0, 0],
                        'targetOrientation': [0, 0, 0, 1], 'fovy': 45.0, 'near': 0.01,
                        'far': 5000},
        'followMode': 'follow-position',
        'followTf': 'base_link',
        'scene': {'enableStats': False, 'transforms': {'showLabel': False, 'axisScale': 0.5}},
        'transforms': {},
        'topics': {scene.BALL_TOPIC: {'visible': True}, scene.FLOOR_TOPIC: {'visible': True},
                   '/markers': {'visible': False}, '/planned_ball_trace': {'visible': False}},
        'layers': {'grid': {'visible': True, 'frameLocked': True, 'label': 'Floor',
                            'instanceId': 'grid', 'layerId': 'foxglove.Grid', 'frameId': 'odom',
                            'size': 4, 'divisions': 40, 'lineWidth': 1, 'color': '#248eff40',
                            'position': [0, 0, 0], 'rotation': [0, 0, 0]}},
        'publish': {'type': 'point', 'poseTopic': '/move_base_simple/goal',
                    'pointTopic': '/clicked_point', 'poseEstimateTopic': '/initialpose'},
        'imageMode': {},
    }
    tracking = _plot('Tracking error [m]', [
        _series(f'{scene.TRACKING_TOPIC}.error', 'to where the plan is now'),
        _series(f'{scene.TRACKING_TOPIC}.cross_track', 'to the planned path'),
        _series(f'{scene.TRACKING_TOPIC}.distance_to_goal', 'to the goal')], 'm')
    speeds = _plot('Rotor speeds [rad/s]', [
        *(_series(f'{JOINTS_TOPIC}.velocity[{k}]', f'rotor {k + 1}', ROTOR_COLOURS[k])
          for k in range(3)),
        _series(f'{scene.ROTORS_TOPIC}.speed_limit', 'limit', LIMIT_COLOUR, True),
        _series(f'{scene.ROTORS_TOPIC}.negative_speed_limit', '-limit', LIMIT_COLOUR, True)],
        'rad/s')
    volts = _plot('Motor voltages [V]', [
        *(_series(f'{VOLTAGE_TOPIC}.data[{k}]', f'rotor {k + 1}', ROTOR_COLOURS[k])
          for k in range(3)),
        _series(f'{scene.ROTORS_TOPIC}.voltage_limit', 'limit', LIMIT_COLOUR, True),
        _series(f'{scene.ROTORS_TOPIC}.negative_voltage_limit', '-limit', LIMIT_COLOUR, True)],
        'V')
    panels = {
        '3D!sphere': three_d,
        'Plot!tracking': tracking,
        'Plot!rotor_speeds': speeds,
        'Plot!voltages': volts,
        'DiagnosticSummary!diagnostics': {'minLevel': 0, 'pinnedIds': [],
                                          'hardwareIdFilter': '',
                                          'topicToRender': '/diagnostics',
                                          'sortByLevel': True},
        'RawMessages!odom': {'topicPath': '/odom', 'diffEnabled': False,
                             'diffMethod': 'custom', 'diffTopicPath': '',
                             'showFullMessageForDiff': False, 'fontSize': 12},
    }
    arrangement = {
        'direction': 'row', 'splitPercentage': 55, 'first': '3D!sphere',
        'second': {
            'direction': 'column', 'splitPercentage': 70,
            'first': {'direction': 'column', 'splitPercentage': 33, 'first': 'Plot!tracking',
                      'second': {'direction': 'column', 'first': 'Plot!rotor_speeds',
                                 'second': 'Plot!voltages'}},
            'second': {'direction': 'row', 'first': 'DiagnosticSummary!diagnostics',
                       'second': 'RawMessages!odom'}}}
    return {'configById': panels, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0}, 'layout': arrangement}


def text() -> str:
    """Return the layout file's text."""
    return json.dumps(layout(), indent=2) + '\n'


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print('usage: python -m sphere_viz.layout OUT.json', file=sys.stderr)
        return 2
    Path(args[0]).write_text(text())
    print(f'wrote {args[0]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
