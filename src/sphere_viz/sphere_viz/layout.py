"""The Foxglove layout of the live view, ``docs/foxglove_layout.json`` (pure).

Built with the Foxglove SDK's layouts API (``foxglove.layouts``), which writes the layout file
the app imports (Layouts -> Import from file). Left, the 3D panel on the bridge's scene (the
ball followed in ``base_link``, the floor grid in ``odom``) and the robot model from
``/robot_description``, posed by ``/tf`` (the shell's dots and the rotors' notches turn with
the ball and the rotors); right, plots of the tracking error,
the rotor speeds against their limits and the voltages against theirs, above the diagnostics
summary and the raw messages panel on ``/odom``. Rotor speeds and voltages are plotted from the
ROS topics (``/joint_states``, ``rotor_voltage_controller/commands``), so those plots work on a
recorded bag opened directly too; the limits and the tracking error come from the bridge.

    python -m sphere_viz.layout docs/foxglove_layout.json
"""

from __future__ import annotations

import json
from pathlib import Path
import sys

from foxglove import layouts as fl

from sphere_viz import scene

VOLTAGE_TOPIC = '/rotor_voltage_controller/commands'
JOINTS_TOPIC = '/joint_states'
#: the simulator's URDF (sphere_common.urdf), latched
DESCRIPTION_TOPIC = '/robot_description'
ROTOR_COLOURS = ('#e05d5d', '#4fbf5f', '#5d7de0')
LIMIT_COLOUR = '#9a9a9a'


def _series(path: str, label: str, colour: str | None = None,
            dashed: bool = False) -> fl.PlotSeries:
    return fl.PlotSeries(value=path, label=label, enabled=True, color=colour,
                         timestamp_method='receiveTime', line_size=1.0 if dashed else None,
                         line_style='dashed' if dashed else None)


def _plot(title: str, paths: list[fl.PlotSeries], unit: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=paths, show_x_axis_labels=True, show_y_axis_labels=True, show_legend=True,
        legend_display='floating', show_plot_values_in_legend=True, is_synced=True,
        x_axis_val='timestamp', sidebar_dimension=200, following_view_width=20,
        y_axis_label=unit))


def _rotor_plot(title: str, path: str, limit: str, unit: str) -> fl.PlotPanel:
    """Three rotors' values at ``path[k]`` with the bridge's +-limit."""
    return _plot(title, [
        *(_series(f'{path}[{k}]', f'rotor {k + 1}', ROTOR_COLOURS[k]) for k in range(3)),
        _series(f'{scene.ROTORS_TOPIC}.{limit}', 'limit', LIMIT_COLOUR, True),
        _series(f'{scene.ROTORS_TOPIC}.negative_{limit}', '-limit', LIMIT_COLOUR, True)], unit)


def _split(direction: str, *items: tuple[float, fl.Content]) -> fl.SplitContainer:
    return fl.SplitContainer(direction=direction, items=[
        fl.SplitItem(proportion=p, content=c) for p, c in items])


def layout() -> fl.Layout:
    """Return the live view's layout."""
    three_d = fl.ThreeDeePanel(title='Ball, plan and rotors', config=fl.ThreeDeeConfig(
        camera_state=fl.ThreeDeeCameraState(
            distance=1.6, perspective=True, phi=55.0, theta_offset=35.0, target=(0, 0, 0),
            target_offset=(0, 0, 0), target_orientation=(0, 0, 0, 1), fovy=45.0, near=0.01,
            far=5000),
        follow_mode='follow-position', follow_tf='base_link',
        topics={scene.BALL_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                scene.FLOOR_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                DESCRIPTION_TOPIC: fl.BaseRendererUrdfTopicSettings(
                    visible=True, control_mode='transforms', display_mode='visual')},
        layers={'grid': fl.BaseRendererGridLayerSettings(
            visible=True, label='Floor', instance_id='grid', layer_id='foxglove.Grid',
            frame_id='odom', size=4, divisions=40, line_width=1, color='#248eff40',
            position=(0, 0, 0), rotation=(0, 0, 0))}))
    tracking = _plot('Tracking error [m]', [
        _series(f'{scene.TRACKING_TOPIC}.error', 'to where the plan is now'),
        _series(f'{scene.TRACKING_TOPIC}.cross_track', 'to the planned path'),
        _series(f'{scene.TRACKING_TOPIC}.distance_to_goal', 'to the goal')], 'm')
    speeds = _rotor_plot('Rotor speeds [rad/s]', f'{JOINTS_TOPIC}.velocity', 'speed_limit',
                         'rad/s')
    volts = _rotor_plot('Motor voltages [V]', f'{VOLTAGE_TOPIC}.data', 'voltage_limit', 'V')
    diagnostics = fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig(
        min_level=0, pinned_ids=[], hardware_id_filter='', topic_to_render='/diagnostics',
        sort_by_level=True))
    raw = fl.RawMessagesPanel(config=fl.RawMessagesConfig(
        topic_path='/odom', diff_enabled=False, diff_method='custom', diff_topic_path='',
        show_full_message_for_diff=False, font_size=12))
    right = _split('column',
                   (0.7, _split('column', (1.0, tracking), (1.0, speeds), (1.0, volts))),
                   (0.3, _split('row', (1.0, diagnostics), (1.0, raw))))
    return fl.Layout(content=_split('row', (0.55, three_d), (0.45, right)))


def text() -> str:
    """Return the layout file's text: the SDK's JSON, indented."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + '\n'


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
