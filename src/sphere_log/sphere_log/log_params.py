"""Parameter tables of the recorder and the replay nodes (pure)."""

from __future__ import annotations

from sphere_common.param_table import ParamSpec


def topic_selection(verb: str) -> tuple[ParamSpec, ...]:
    """Return the parameters of :class:`sphere_log.topic_filter.TopicFilter` ("record", ...)."""
    return (
        ParamSpec('topics', (), f'topics to {verb}, empty for all [-]', kind='string_array',
                  read_only=True),
        ParamSpec('include_regex', '', f'{verb} topics matching this regex too [-]',
                  kind='string', read_only=True),
        ParamSpec('exclude_regex', '', f'never {verb} topics matching this regex [-]',
                  kind='string', read_only=True),
    )


RECORDER_TABLE: tuple[ParamSpec, ...] = (
    ParamSpec('output', '', 'bag directory to create; empty: sphere_bag_<date>-<time> in the '
              'working directory [-]', kind='string', read_only=True),
    *topic_selection('record'),
    ParamSpec('max_bag_size', 0, 'split files above this size, 0 for no split [bytes]',
              kind='integer', low=0),
    ParamSpec('max_bag_duration', 0.0, 'split files longer than this, 0 for no split [s]',
              low=0.0),
    ParamSpec('flush_interval', 1.0, 'longest time a message stays unwritten (what a SIGKILL '
              'can lose) [s]', low=0.01, read_only=True),
    ParamSpec('queue_depth', 5000, 'subscription history per topic: how large a burst is '
              'absorbed [-]', kind='integer', low=1, read_only=True),
    ParamSpec('discovery_interval', 0.5, 'how often new topics are looked for [s]', low=0.01,
              read_only=True),
)

REPLAY_TABLE: tuple[ParamSpec, ...] = (
    ParamSpec('bag', '', 'bag directory or .mcap file to play (or the BAG argument) [-]',
              kind='string', read_only=True),
    ParamSpec('rate', 1.0, 'playback rate (--rate) [-]', low=1e-3, high=1000.0,
              read_only=True),
    ParamSpec('start_offset', 0.0, 'start this far into the bag (--start) [s]', low=0.0,
              read_only=True),
    ParamSpec('delay', 0.0, 'wait this long before playing (--delay) [s]', low=0.0,
              read_only=True),
    ParamSpec('loop', False, 'play again from the start when done (--loop) [-]', kind='bool',
              read_only=True),
    ParamSpec('start_paused', False, 'start paused (--start-paused): nothing is published '
              'until the ~/resume or ~/toggle_pause service, or the space key [-]', kind='bool',
              read_only=True),
    ParamSpec('wait_for_subscribers', 5.0, 'before playing, watch the graph for up to this long '
              '(3.2 s at least, one discovery announcement period) until every subscription '
              'on a replayed topic has matched its publisher (--wait-for-subscribers), 0 to '
              'play at once [s]', low=0.0, read_only=True),
    ParamSpec('clock', False, 'publish /clock from bag time (--clock) [-]', kind='bool',
              read_only=True),
    ParamSpec('clock_rate_hz', 100.0, 'rate of /clock between messages with clock [Hz]',
              low=1.0, high=10000.0, read_only=True),
    ParamSpec('topics', (), 'play only these topics, empty for all (--topics) [-]',
              kind='string_array', read_only=True),
    ParamSpec('exclude_topics', (), 'never play these topics (--exclude) [-]',
              kind='string_array', read_only=True),
    ParamSpec('remap', (), 'topic remappings FROM:=TO (--remap) [-]', kind='string_array',
              read_only=True),
)
