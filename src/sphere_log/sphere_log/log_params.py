"""Parameter tables of the recorder and the replay nodes (pure)."""

from __future__ import annotations

from sphere_common.param_table import ParamSpec

RECORDER_TABLE: tuple[ParamSpec, ...] = (
    ParamSpec('output', 'sphere_bag', 'bag directory to create [-]', kind='string',
              read_only=True),
    ParamSpec('topics', (), 'topics to record, empty for all [-]', kind='string_array',
              read_only=True),
    ParamSpec('include_regex', '', 'record topics matching this regex too [-]', kind='string',
              read_only=True),
    ParamSpec('exclude_regex', '', 'never record topics matching this regex [-]',
              kind='string', read_only=True),
    ParamSpec('max_bag_size', 0, 'split files above this size, 0 for no split [bytes]',
              kind='integer', low=0),
    ParamSpec('max_bag_duration', 0.0, 'split files longer than this, 0 for no split [s]',
              low=0.0),
    ParamSpec('flush_interval', 1.0, 'longest time a message stays unwritten [s]', low=0.01),
)

REPLAY_TABLE: tuple[ParamSpec, ...] = (
    ParamSpec('bag', '', 'bag directory or .mcap file to play [-]', kind='string',
              read_only=True),
    ParamSpec('rate', 1.0, 'playback rate [-]', low=1e-3, high=1000.0),
)
