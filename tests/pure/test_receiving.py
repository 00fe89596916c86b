"""The recorder's receive loop and drop counting, on fakes (no ROS, no threads but the test's)."""

import threading

import pytest

from sphere_log.receiving import bag_items, DropCounter, ReceiveLoop


def test_drops_are_the_gaps_between_sequence_numbers():
    counter = DropCounter()
    assert counter.count([1, 2, 3]) == 0
    assert counter.count([6, 7]) == 2          # 4 and 5 lost, across batches
    assert counter.count([0, 8, 0, 11]) == 2   # 0 is 'unknown' and skipped; 9, 10 lost
    assert counter.count([]) == 0
    assert (counter.last, counter.drops) == (11, 4)


def test_a_repeated_or_older_number_is_no_drop():
    counter = DropCounter()
    assert counter.count([5, 5, 3, 4]) == 0
    assert counter.drops == 0


def test_bag_items_use_receive_and_source_times_or_now():
    batch = [(b'a', 10, 7, 1), (b'b', 0, 0, 2)]
    assert bag_items(batch, 99) == [(b'a', 10, 7), (b'b', 99, 99)]


class FakeTopics:
    """Queues per topic that the loop takes from; the test puts messages in."""

    def __init__(self, names):
        self.queues = {n: [] for n in names}
        self.written = []       # (topic, [data...]) in write order
        self.lock = threading.Lock()
        self.waits = []

    def publish(self, name, *numbers):
        self.queues[name].extend((f'{name}{k}'.encode(), k, k, k) for k in numbers)

    def loop(self, sources=None):
        return ReceiveLoop(self.lock, sources or (lambda: tuple(self.queues)), self.wait,
                           self.take, self.write, lambda name: name)

    def wait(self, sources, timeout):
        self.waits.append(timeout)

    def take(self, name):
        batch, self.queues[name] = self.queues[name], []
        return batch

    def write(self, name, batch):
        assert self.lock.locked(), 'write is called with the lock held'
        self.written.append((name, [d for d, *_ in batch]))

    def data(self, name):
        return [d for topic, batch in self.written if topic == name for d in batch]


def test_every_message_is_written_once_in_order():
    topics = FakeTopics(['/a', '/b'])
    loop = topics.loop()
    topics.publish('/a', 1, 2)
    loop.step()
    topics.publish('/a', 3)
    topics.publish('/b', 1)
    loop.step()
    assert topics.data('/a') == [b'/a1', b'/a2', b'/a3']
    assert topics.data('/b') == [b'/b1']
    assert not loop.pending


def test_while_a_flush_holds_the_lock_taking_goes_on_and_nothing_is_lost():
    topics = FakeTopics(['/a'])
    loop = topics.loop()
    topics.lock.acquire()                  # the executor thread flushes a chunk
    for k in range(1, 4):
        topics.publish('/a', k)
        loop.step()
    assert topics.written == []            # taken, pending, not written
    assert topics.queues['/a'] == []
    assert topics.waits[-1] < topics.waits[0]   # waits briefly while a batch is pending
    topics.lock.release()
    topics.publish('/a', 4)
    loop.step()
    assert topics.written == [('/a', [b'/a1', b'/a2', b'/a3', b'/a4'])]   # one batch, in order


def test_at_stop_what_is_pending_is_written():
    topics = FakeTopics(['/a'])
    loop = topics.loop()
    topics.lock.acquire()
    topics.publish('/a', 1, 2)
    loop.step()
    topics.lock.release()
    loop.stop.set()
    loop.run()                              # stops at once, drains the pending batch
    assert topics.data('/a') == [b'/a1', b'/a2']


def test_with_nothing_to_read_the_loop_neither_waits_on_rcl_nor_takes():
    topics = FakeTopics(['/a'])
    loop = topics.loop(sources=lambda: ())
    loop.stop.set()                         # the idle wait returns at once
    loop.step()
    assert topics.waits == [] and topics.written == []


def test_min_period_gathers_messages_into_fewer_takes():
    """With min_period the loop waits out the rest of the period before it takes again."""
    topics = FakeTopics(['/a'])
    now = [100.0]
    pauses = []

    def pause(seconds):
        pauses.append(seconds)
        now[0] += seconds
    loop = ReceiveLoop(topics.lock, lambda: ('/a',), topics.wait, topics.take, topics.write,
                       lambda name: name, min_period=0.01, clock=lambda: now[0], pause=pause)
    topics.publish('/a', 1)
    loop.step()                     # the first take is at once
    assert pauses == []
    now[0] += 0.004
    topics.publish('/a', 2, 3)
    loop.step()                     # 4 ms later: waits the other 6 ms, then takes both
    assert pauses == [pytest.approx(0.006)]
    now[0] += 0.02
    topics.publish('/a', 4)
    loop.step()                     # a period later: at once
    assert len(pauses) == 1
    assert topics.written == [('/a', [b'/a1']), ('/a', [b'/a2', b'/a3']), ('/a', [b'/a4'])]
