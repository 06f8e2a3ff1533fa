"""Which (epoch, version) of a versioned message to accept (issue 17 item 2); pure.

A publisher numbers its messages 1, 2, 3, ... within an epoch -- its incarnation, 1 for the
first process of a node and one more for every restart -- and announces the epoch in each
message. A receiver keeps, per publisher, the newest (epoch, version) it accepted and takes a
message when it is newer by a bounded step:
  same epoch:   V < v <= V + max_jump         (lost messages are fine: the step is bounded)
  newer epoch:  E < e <= E + max_epoch_jump and v <= max_jump   (a restart counts from 1)
The first message of a publisher is taken when it is plausible -- epoch <= max_epoch_jump,
count <= max_first -- since a receiver that restarted mid-game cannot know where the count
stood; a forged first one with a huge version (the issue-14 attack froze the pursuer on it)
is a jump. A message at or below the newest is "old" (a duplicate,
or one from a dead incarnation), ignored; one beyond the bound is a "jump", rejected and
counted -- a corrupt or replayed-from-the-future number must not freeze the receiver on a
version nobody will ever exceed. Forgery itself is the access control's job.
"""

from __future__ import annotations

from dataclasses import dataclass, field

ACCEPT, OLD, JUMP = "accept", "old", "jump"
EPOCH_SHIFT = 32  # PartitionMsg.version = epoch << 32 | count (the schema's one version field)


def pack(epoch: int, count: int) -> int:
    return (epoch << EPOCH_SHIFT) | count


def unpack(version: int) -> tuple[int, int]:
    """(epoch, count) of a packed version."""
    return version >> EPOCH_SHIFT, version & ((1 << EPOCH_SHIFT) - 1)


@dataclass
class VersionGate:
    max_jump: int = 10_000  # ~15 min of updates at 10 Hz lost in a row
    max_epoch_jump: int = 100  # restarts the receiver may miss (the supervisor allows 5)
    max_first: int = 1_000_000  # a first message's count: ~28 h of updates at 10 Hz
    newest: dict = field(default_factory=dict)  # publisher -> (epoch, version)
    counts: dict = field(default_factory=lambda: {ACCEPT: 0, OLD: 0, JUMP: 0})

    def offer(self, publisher: str, epoch: int, version: int) -> str:
        """ACCEPT (and remember), OLD or JUMP for one message."""
        verdict = self._judge(publisher, epoch, version)
        self.counts[verdict] += 1
        if verdict == ACCEPT:
            self.newest[publisher] = (epoch, version)
        return verdict

    def _judge(self, publisher: str, epoch: int, version: int) -> str:
        if epoch < 0 or version < 0:
            return JUMP
        last = self.newest.get(publisher)
        if last is None:
            return ACCEPT if epoch <= self.max_epoch_jump and version <= self.max_first \
                else JUMP
        e0, v0 = last
        if epoch == e0:
            if version <= v0:
                return OLD
            return ACCEPT if version - v0 <= self.max_jump else JUMP
        if epoch < e0:
            return OLD
        if epoch - e0 <= self.max_epoch_jump and version <= self.max_jump:
            return ACCEPT
        return JUMP
