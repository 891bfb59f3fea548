# Rule: a packet is built greedily and always knows its exact size: nothing is added that
# would take it past max_bytes, and a checkpoint can be rolled back so a bundle of values
# goes in whole or not at all. Pure; the format is codec.py's (docs/replication.md).
"""PacketBuilder: one link packet, value by value, within max_bytes."""

from __future__ import annotations

from collections.abc import Sequence

from wm_client.interest import Interest
from wm_client.model import PropertyValue
from wm_client.vocabulary import PROPERTIES
from wm_server.sync.auth import TAG_BYTES, seal
from wm_server.sync.interests_wire import encode_interests
from wm_server.sync.packet import (
    ACK_MASK,
    ACK_WINDOW,
    GROUP_FLAG_BITS,
    GROUP_HAS_CLASS,
    GROUP_MULTI,
    GROUP_SWITCH,
    VERSION_BYTE,
    AckEntry,
    short_hash,
    source_bytes,
)
from wm_server.sync.varint import (
    svarint_bytes,
    uvarint_bytes,
    uvarint_size,
)
from wm_server.sync.wire import (
    PROPERTY_INDEX,
    encode_class,
    encode_payload,
    encode_time,
    entity_code,
)


def _ack_bytes(ack: AckEntry, roster: Sequence[str]) -> bytes:
    if not 0 <= ack.missing_mask < 1 << ACK_WINDOW:
        raise ValueError(f"ack mask {ack.missing_mask} is not a {ACK_WINDOW}-bit mask")
    return b"".join((
        source_bytes(ack.peer, roster), (ack.highest_seq & ACK_MASK).to_bytes(3, "big"),
        uvarint_bytes(ack.missing_mask), short_hash(ack.interest_hash).to_bytes(3, "big"),
    ))


class _Group:
    """Consecutive values of one (source, entity, class) in a packet being built."""

    __slots__ = ("body_bytes", "cls", "entity", "key", "switch", "values")

    def __init__(self, key: tuple[str, str, str | None], switch: bytes, e_code: int,
                 e_text: bytes, cls_code: int) -> None:
        self.key = key
        self.entity = e_code
        self.switch = switch  # the source's id when it differs from the previous group's
        self.cls = cls_code
        # the first three items are the switch, the entity's text and the class code
        self.values: list[bytes] = [switch, e_text, uvarint_bytes(cls_code) if cls_code else b""]
        self.body_bytes = sum(len(v) for v in self.values)

    def append(self, item: bytes) -> None:
        self.values.append(item)
        self.body_bytes += len(item)

    def pop(self) -> None:
        self.body_bytes -= len(self.values.pop())

    def truncate(self, length: int) -> None:
        del self.values[length:]
        self.body_bytes = sum(len(v) for v in self.values)

    def _flags(self, n: int) -> int:
        return (GROUP_HAS_CLASS if self.cls else 0) | (GROUP_MULTI if n > 1 else 0) | (
            GROUP_SWITCH if self.switch else 0)

    def header(self) -> bytes:
        n = len(self.values) - 3
        head = uvarint_bytes((self.entity << GROUP_FLAG_BITS) | self._flags(n))
        return head + uvarint_bytes(n - 2) if n > 1 else head

    def size(self) -> int:
        n = len(self.values) - 3
        head = uvarint_size((self.entity << GROUP_FLAG_BITS) | self._flags(n))
        return head + (uvarint_size(n - 2) if n > 1 else 0) + self.body_bytes

    def encode(self) -> bytes:
        return self.header() + b"".join(self.values)


class PacketBuilder:
    """Builds one packet greedily: header first, then values while they fit in max_bytes.

    ``size_bytes`` is always the exact size ``finish()`` will return, tag included.
    ``checkpoint()`` / ``rollback(mark)`` undo the values added since the mark.
    """

    def __init__(
        self,
        *,
        key: bytes,
        source: str,
        packet_seq: int,
        base_time_s: float,
        interest_hash: int,
        max_bytes: int,
        roster: Sequence[str] = (),
    ) -> None:
        self._key = key
        self._roster = tuple(roster)
        self._source = source
        self.max_bytes = max_bytes
        self._empty_args = (key, source, packet_seq, base_time_s, interest_hash)
        self._base_units = encode_time(base_time_s)
        self._head = b"".join((
            VERSION_BYTE, source_bytes(source, self._roster), uvarint_bytes(packet_seq),
            svarint_bytes(self._base_units), (interest_hash & 0xFFFFFFFF).to_bytes(4, "big"),
        ))
        self._acks: list[bytes] = []
        self._interests = b""
        self._groups: list[_Group] = []
        self._closed_bytes = 0  # encoded size of every group but the open (last) one
        self._prev_units = self._base_units
        self._prev_seq: dict[str, int] = {}
        self.values: list[PropertyValue] = []
        self.has_interests = False
        self.ack_count = 0
        self._fixed_bytes = 0
        self._fix()

    def _fix(self) -> None:
        """Recompute the size of everything but the values (after acks or interests)."""
        self._fixed_bytes = (
            len(self._head) + uvarint_size((len(self._acks) << 1) | self.has_interests)
            + sum(len(a) for a in self._acks) + len(self._interests) + TAG_BYTES)

    @property
    def size_bytes(self) -> int:
        """The exact size of the packet as built so far."""
        open_bytes = self._groups[-1].size() if self._groups else 0
        return self._fixed_bytes + self._closed_bytes + open_bytes

    @property
    def room_bytes(self) -> int:
        """Bytes still free under max_bytes (negative if the header alone is too big)."""
        return self.max_bytes - self.size_bytes

    def fits(self) -> bool:
        """True if the packet as built so far is within max_bytes."""
        return self.size_bytes <= self.max_bytes

    def set_acks(self, acks: Sequence[AckEntry]) -> bool:
        """Put ack entries in the header if they fit; True if they did."""
        old = self._acks
        self._acks = [_ack_bytes(a, self._roster) for a in acks]
        self._fix()
        if not self.fits():
            self._acks = old
            self._fix()
            return False
        self.ack_count = len(acks)
        return True

    def set_interests(self, interests: Sequence[Interest]) -> bool:
        """Put the sender's interest list in the packet if it fits; True if it did."""
        old = self._interests, self.has_interests
        self._interests, self.has_interests = encode_interests(interests), True
        self._fix()
        if not self.fits():
            self._interests, self.has_interests = old
            self._fix()
            return False
        return True

    def checkpoint(self) -> tuple[int, int, int, dict[str, int], int]:
        """A mark to :meth:`rollback` to."""
        open_len = len(self._groups[-1].values) if self._groups else 0
        return (len(self._groups), open_len, self._prev_units, dict(self._prev_seq),
                len(self.values))

    def rollback(self, mark: tuple[int, int, int, dict[str, int], int]) -> None:
        """Forget every value added since ``mark`` was taken."""
        n_groups, open_len, self._prev_units, prev_seq, n_values = mark
        self._prev_seq = dict(prev_seq)
        del self._groups[n_groups:]
        if self._groups:
            self._groups[-1].truncate(open_len)
        del self.values[n_values:]
        self._closed_bytes = sum(g.size() for g in self._groups[:-1])

    def try_add(self, value: PropertyValue, entity_class: str | None) -> bool:
        """Append ``value`` if the packet stays within max_bytes; True if it was added.

        ``entity_class`` None sends no class (the receiver knows the entity already).
        WireError if the value has no wire form (its number or time is out of range).
        """
        term = PROPERTIES[PROPERTY_INDEX[value.prop]]
        raw, payload = encode_payload(term, value.value, self._roster)
        units = encode_time(value.timestamp_s)
        source = value.source
        prev_seq = self._prev_seq.get(source, 0)
        item = b"".join((uvarint_bytes((PROPERTY_INDEX[value.prop] << 1) | raw), payload,
                         svarint_bytes(self._prev_units - units),
                         svarint_bytes(value.seq - prev_seq)))
        key = (source, value.entity, entity_class)
        groups = self._groups
        extend = bool(groups) and groups[-1].key == key
        if extend:
            groups[-1].append(item)
        else:
            previous = groups[-1].key[0] if groups else self._source
            switch = source_bytes(source, self._roster) if source != previous else b""
            e_code, e_text = entity_code(value.entity, self._roster)
            group = _Group(key, switch, e_code, e_text, encode_class(entity_class))
            group.append(item)
            self._closed_bytes += groups[-1].size() if groups else 0
            groups.append(group)
        if self.fits():
            self._prev_units = units
            self._prev_seq[source] = value.seq
            self.values.append(value)
            return True
        if extend:
            groups[-1].pop()
        else:
            groups.pop()
            self._closed_bytes -= groups[-1].size() if groups else 0
        return False

    def fits_alone(self, value: PropertyValue, entity_class: str | None) -> bool:
        """True if ``value`` fits in a packet of this size that holds nothing else (no
        acks, interests or other values): False means it never will. WireError as
        :meth:`try_add`."""
        key, source, packet_seq, base_time_s, interest_hash = self._empty_args
        empty = PacketBuilder(key=key, source=source, packet_seq=packet_seq,
                              base_time_s=base_time_s, interest_hash=interest_hash,
                              max_bytes=self.max_bytes, roster=self._roster)
        return empty.try_add(value, entity_class)

    def finish(self) -> bytes:
        """The sealed packet bytes (at most max_bytes when ``fits()``)."""
        body = b"".join((
            self._head, uvarint_bytes((len(self._acks) << 1) | self.has_interests),
            *self._acks, self._interests, *(g.encode() for g in self._groups),
        ))
        return seal(self._key, body)


