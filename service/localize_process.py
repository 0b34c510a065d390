"""The localizer in a process of its own, so its work never waits for the event loop's GIL.

Why (issue 14): in one process the localize worker thread and the event loop share the GIL,
and a localization takes it back some 150 times (numpy and torch drop it around every op on
a 64x64 map: the channel copies, the peaks, the heatmap encoding; the compiled forward
itself takes it four times mid-pass, to release the Python objects of its input tensors).
While the loop is busy (reading the next requests, answering 503s) each of those is a
chance to lose the GIL for up to a switch interval. Measured in process with a thread
running Python beside the worker: one answer 7.9 ms alone and 31 ms beside it (9.5 ms of
CPU), the compiled forward alone 6.3 ms and 23.8 ms. A child process has its own GIL: the
loop only moves bytes to it and back.

The protocol is one duplex pipe (a socketpair) in ``multiprocessing.Connection`` frames (a
4-byte big-endian length, then the bytes): the parent writes each request's number, a kind
byte and the request, and reads the answers from the event loop itself (asyncio streams on
its end of the pipe, no helper thread to take the GIL). The child answers in its main thread
every request waiting in the pipe at once (up to ``max_batch`` a stack; in a thread pool when
batch invariance is off) and writes back a pickled ``(number, "ok", json, model[, stack
size])``, ``(number, "heat", float32 bytes, model[, stack size])`` or ``(number, "problem",
slug, detail, errors, headers)``. The child exits when the pipe closes (the parent stopped or
died). Two kinds of request:

- ``n``, a network's (``full``, ``no-graph``; the child names them and their channels when it
  is ready): the parent checks and decodes the map and puts it in the network's channel
  order (``check_localize_request``, ``decode_request_map``, ``map_channels``), sends it as
  bits (a 0/1 map, the ``bits-b64`` one) or float32, with the model's text and target index;
  the child only stacks and runs the forward and sends the heatmap back; the parent builds
  the answer (``answer_heatmap``: peaks, uncertainty, encoding, the checks of
  ``run_localize``). Why (issue 14): at c=64 the child is the bottleneck, 97% busy, and
  14% of its time was that per-map work (py-spy: decoding 2.9%, channel mapping 2.0%, the
  answer 4.7%, ...) while the parent was 20% busy. The bytes are those ``run_localize``
  gives (tests/test_service_localizer_process.py).
- ``j``, the JSON body as it came, for every other model (the baselines) and maps too big to
  decode on the event loop (``PARENT_DECODE_MAX_CELLS``): the child answers it with
  ``run_localize`` (``run_localize_many`` for several), the same code as in process.
"""

from __future__ import annotations

import asyncio
import base64
import binascii
import contextlib
import logging
import multiprocessing
import os
import pickle
import signal
import socket
import struct
import threading
import time
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from thinkbot.client.maps import MapEncoding
from thinkbot.client.schema import FieldError, LocalizeRequest, LocalizeResponse
from thinkbot.models.localizer.base import LocalizerConfig
from thinkbot.models.localizer.common import map_channels
from thinkbot.models.localizer.inference import channel_index, model_text
from thinkbot.service.errors import InternalError, NotReady, ProblemError
from thinkbot.service.localize import answer_heatmap, check_localize_request, decode_request_map
from thinkbot.service.settings import Limits

__all__ = ["PARENT_DECODE_MAX_CELLS", "ProcessLocalizer"]

_log = logging.getLogger("thinkbot.service")
_HEADER = struct.Struct("!i")  # multiprocessing.Connection's frame header
_KEY = 8  # each request's number, the first bytes of its frame, echoed in the answer
_JSON, _NETWORK = b"j", b"n"  # the kind byte after the number (see the module doc)
# The most map cells (C_model x H x W) the parent decodes on its event loop: about 5 ms
# there; a bigger map goes to the child as JSON rather than hold up every other request.
# The bench's 85-channel 64x64 map is 348,160 cells, about 0.3 ms.
PARENT_DECODE_MAX_CELLS = 4_000_000


@dataclass(frozen=True)
class _Network:
    """What the parent needs to prepare a network's input: the child's ``ready`` says."""

    channels: list[str]
    use_instruction: bool


def _problem_classes() -> dict[str, type[ProblemError]]:
    found: dict[str, type[ProblemError]] = {}
    todo = list(ProblemError.__subclasses__())
    while todo:
        cls = todo.pop()
        found[cls.slug] = cls
        todo += cls.__subclasses__()
    return found


def _frame(answer: LocalizeResponse | ProblemError) -> tuple[Any, ...]:
    if isinstance(answer, ProblemError):
        errors = [e.model_dump() for e in answer.errors] if answer.errors is not None else None
        return ("problem", answer.slug, answer.detail, errors, answer.headers)
    return ("ok", answer.model_dump_json().encode(), answer.model)


def _internal(exc: Exception) -> tuple[Any, ...]:
    return ("problem", "internal-error", f"the localizer failed ({type(exc).__name__})")


def _answer_many(localizer: Any, limits: Limits, bodies: list[bytes]) -> list[tuple[Any, ...]]:
    """``_answer`` for every request the child took at once: one ``run_localize_many``."""
    from thinkbot.service.localize import run_localize_many

    frames: list[tuple[Any, ...] | None] = [None] * len(bodies)
    requests: list[tuple[int, LocalizeRequest]] = []
    for i, body in enumerate(bodies):
        try:
            requests.append((i, LocalizeRequest.model_validate_json(body)))
        except Exception as exc:  # the parent validated it already; a guard, not a path
            frames[i] = _internal(exc)
    try:
        answers = run_localize_many(localizer, [r for _, r in requests], limits)
        for (i, _), answer in zip(requests, answers, strict=True):
            frames[i] = _frame(answer)
    except Exception as exc:  # run_localize_many maps the localizer's own failures
        _log.exception("the localizer process failed on a batch")
        for i, _ in requests:
            frames[i] = _internal(exc)
    return [f for f in frames if f is not None]


def _unpack(job: tuple[Any, ...], out: np.ndarray) -> None:
    """One ``_NETWORK`` request's map into its place in the stack (``_prepare``'s bytes)."""
    _, _, _, shape, bits, data = job
    if bits:
        out[...] = np.unpackbits(np.frombuffer(data, np.uint8), count=out.size).reshape(shape)
    else:
        out[...] = np.frombuffer(data, np.float32).reshape(shape)


def _answer_network(localizer: Any, max_batch: int, payloads: list[bytes]) -> list[tuple[Any, ...]]:
    """Heatmaps for ``_NETWORK`` requests: each network's maps stacked by shape as
    ``shape_groups`` allows (each answer the bits it gets alone), ``max_batch`` a pass."""
    import torch

    from thinkbot.models.localizer.inference import shape_groups

    jobs = [pickle.loads(p) for p in payloads]  # (model, text, target, shape, bits, data)
    frames: list[tuple[Any, ...]] = [_internal(RuntimeError())] * len(jobs)
    by_model: dict[str, list[int]] = defaultdict(list)
    for i, job in enumerate(jobs):
        by_model[job[0]].append(i)
    networks = localizer.networks
    for name, idx in by_model.items():
        for group in shape_groups([jobs[i][3] for i in idx]):
            members = [idx[g] for g in group]
            for s in range(0, len(members), max_batch):
                chunk = members[s : s + max_batch]
                try:
                    batch = np.empty((len(chunk), *jobs[chunk[0]][3]), dtype=np.float32)
                    for j, i in enumerate(chunk):
                        _unpack(jobs[i], batch[j])
                    heat = networks[name].heatmaps_stacked(
                        [jobs[i][1] for i in chunk],
                        torch.from_numpy(batch),
                        [jobs[i][2] for i in chunk],
                    )
                except Exception as exc:  # as run_localize maps a failing localizer
                    _log.exception("the localizer process failed on a stack")
                    for i in chunk:
                        frames[i] = _internal(exc)
                    continue
                for j, i in enumerate(chunk):
                    frames[i] = ("heat", heat[j].tobytes(), name)
    return frames


def _answer(localizer: Any, limits: Limits, body: bytes) -> tuple[Any, ...]:
    from thinkbot.service.localize import run_localize

    try:
        request = LocalizeRequest.model_validate_json(body)  # validated by the parent already
        response = run_localize(localizer, request, limits)
    except ProblemError as exc:
        errors = [e.model_dump() for e in exc.errors] if exc.errors is not None else None
        return ("problem", exc.slug, exc.detail, errors, exc.headers)
    except Exception as exc:  # run_localize maps the localizer's own failures; this is the rest
        _log.exception("the localizer process failed on a request")
        return _internal(exc)
    return ("ok", response.model_dump_json().encode(), response.model)


def _prepare(request: LocalizeRequest, limits: Limits, name: str, network: _Network) -> bytes:
    """A ``_NETWORK`` request: checked and decoded as ``run_localize`` does (its 413 and 422
    raised here), the map in the network's channel order as bits for a ``bits-b64`` map
    (every cell 0 or 1), else as float32; the model's text and target index."""
    check_localize_request(request, limits)
    m = request.map
    shape = (len(network.channels), m.height, m.width)
    data = _packed_channels(request, network.channels)
    bits = data is not None
    if data is None:
        mapped = map_channels(decode_request_map(request), m.categories, network.channels)
        bits = m.encoding is MapEncoding.BITS_B64
        data = np.packbits(mapped != 0).tobytes() if bits else mapped.tobytes()
    text = model_text(request.text, request.instruction, network.use_instruction)
    target = channel_index(network.channels, request.target.value if request.target else None)
    return pickle.dumps((name, text, target, shape, bits, data))


def _packed_channels(request: LocalizeRequest, channels: list[str]) -> bytes | None:
    """A ``bits-b64`` map whose channels are whole bytes (H x W a multiple of 8, as 64 x 64
    is) in ``channels``' order, still packed: ``map_channels`` of its decoding, packed again,
    without either (each a megabyte of float32 per 64-channel 64x64 map, whose fresh pages
    made them 13% each of the parent's time under load). None for any other map, and for
    bad data (``decode_request_map`` then says what is wrong)."""
    m = request.map
    row = m.height * m.width // 8  # bytes a channel
    if (
        m.encoding is not MapEncoding.BITS_B64
        or (m.height * m.width) % 8
        or not isinstance(m.data, str)
    ):
        return None
    try:
        raw = base64.b64decode(m.data, validate=True)
    except (binascii.Error, ValueError):
        return None
    if len(raw) != len(m.categories) * row:
        return None
    index = {name: i for i, name in enumerate(m.categories)}  # names are unique (the schema)
    pairs = [(j, index[name]) for j, name in enumerate(channels) if name in index]
    out = np.zeros((len(channels), row), dtype=np.uint8)
    if pairs:
        to, frm = zip(*pairs, strict=True)
        out[list(to)] = np.frombuffer(raw, dtype=np.uint8).reshape(len(m.categories), row)[
            list(frm)
        ]
    return out.tobytes()


def _child_main(conn: Connection, config_json: str, limits_json: str) -> None:
    """The child: build the localizer, say ready (or why not), then answer until EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the child stops
    try:
        from thinkbot.models.localizer import build_localizer

        config = LocalizerConfig.model_validate_json(config_json)
        localizer = build_localizer(config)
        limits = Limits.model_validate_json(limits_json)
    except Exception as exc:
        conn.send_bytes(pickle.dumps(("failed", f"{type(exc).__name__}: {exc}")))
        return
    # The networks the parent may send prepared maps for (none when maps stack without
    # batch invariance: the thread pool below answers JSON only).
    networks = getattr(localizer, "networks", {}) if config.batch_invariant else {}
    table = {
        name: (list(net.model.config.channels), bool(net.model.config.use_instruction))
        for name, net in networks.items()
    }
    conn.send_bytes(pickle.dumps(("ready", os.getpid(), table, config.default_model.value)))
    # Batch-invariant (the default): answered here, in the thread that built the localizer,
    # every request waiting in the pipe at once (up to max_batch), so under load one stacked
    # forward serves them all and each answer is still the bits it gets alone (the fused
    # forward is batch-invariant). A lone request is read and answered alone, at once.
    # Stacked without that guarantee (batch_invariant off), each request runs in a thread of
    # its own and the network's batcher stacks them.
    pool = None if config.batch_invariant else ThreadPoolExecutor(config.max_batch)
    send_lock = threading.Lock()

    def answer(key: bytes, body: bytes) -> None:
        frame = pickle.dumps((key, *_answer(localizer, limits, body)))
        with send_lock:
            conn.send_bytes(frame)

    while True:
        try:
            messages = [conn.recv_bytes()]
            while pool is None and len(messages) < config.max_batch and conn.poll(0):
                messages.append(conn.recv_bytes())
        except (EOFError, OSError):
            break
        if pool is not None:  # JSON only (the parent knows no networks then)
            pool.submit(answer, messages[0][:_KEY], messages[0][_KEY + 1 :])
            continue
        json_ = [m for m in messages if m[_KEY : _KEY + 1] == _JSON]
        prepared = [m for m in messages if m[_KEY : _KEY + 1] == _NETWORK]
        answered: list[tuple[Any, ...]] = []
        if len(json_) == 1:
            answered = [_answer(localizer, limits, json_[0][_KEY + 1 :])]
        elif json_:
            answered = _answer_many(localizer, limits, [m[_KEY + 1 :] for m in json_])
        if prepared:
            payloads = [m[_KEY + 1 :] for m in prepared]
            answered += _answer_network(localizer, config.max_batch, payloads)
        for message, frame in zip([*json_, *prepared], answered, strict=True):
            # An answer says how many requests the child took with it (``largest_stack``).
            extra = (len(messages),) if frame[0] in ("ok", "heat") and len(messages) > 1 else ()
            conn.send_bytes(pickle.dumps((message[:_KEY], *frame, *extra)))
    if pool is not None:
        pool.shutdown(wait=True)
    localizer.close()


class _Child:
    """One localizer child process and its pipe (``ProcessLocalizer`` holds one or more).
    ``await start()`` once (returns when the child's models are loaded; raises with the
    child's reason when they fail), then ``await localize_json(body)`` per request from the
    event loop."""

    def __init__(self, config: LocalizerConfig, limits: Limits) -> None:
        self._config = config
        self._limits = limits
        self._process: Any = None
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._pending: dict[bytes, asyncio.Future[tuple[Any, ...]]] = {}
        self._sent = 0
        self._read_task: asyncio.Task[None] | None = None
        self.failure: str | None = None  # why the child stopped answering, once it has
        self.answered = 0  # answers read back (tests check that every child gets work)
        self.largest_stack = 1  # the most requests the child has taken at once, so far
        self._closing = False
        self._problems = _problem_classes()
        self._networks: dict[str, _Network] = {}  # from the child's ready (see the module doc)
        self._default_model = ""
        self.prepared = 0  # requests sent as a network's prepared map (tests check the path)

    @property
    def pid(self) -> int | None:
        return None if self._process is None else int(self._process.pid)

    @property
    def in_flight(self) -> int:
        """Requests sent to this child and not answered yet."""
        return len(self._pending)

    async def start(self) -> None:
        ctx = multiprocessing.get_context("spawn")  # fork would copy the loop's threads' state
        parent_conn, child_conn = ctx.Pipe(duplex=True)  # a socketpair on Linux
        process = ctx.Process(
            target=_child_main,
            args=(child_conn, self._config.model_dump_json(), self._limits.model_dump_json()),
            name="thinkbot-localizer",
            daemon=True,
        )
        try:
            process.start()
        except BaseException:
            # Kept only once started: ``aclose`` joins ``_process``, and joining one that
            # never started raises an AssertionError that would hide this error (e.g. the
            # RuntimeError spawn raises in a script without an ``if __name__ ==
            # "__main__":`` guard, which says what to do).
            parent_conn.close()
            child_conn.close()
            raise
        self._process = process
        child_conn.close()
        sock = socket.socket(fileno=os.dup(parent_conn.fileno()))
        parent_conn.close()
        self._reader, self._writer = await asyncio.open_unix_connection(sock=sock)
        first = await self._read_frame()
        if first is None or first[0] != "ready":
            reason = first[1] if first is not None else "it exited while loading"
            await self.aclose()
            raise RuntimeError(f"the localizer process did not start: {reason}")
        _, _, table, self._default_model = first
        self._networks = {name: _Network(*spec) for name, spec in table.items()}
        self._read_task = asyncio.create_task(self._read_answers(), name="thinkbot-localizer-io")

    async def _read_frame(self) -> tuple[Any, ...] | None:
        assert self._reader is not None
        try:
            (size,) = _HEADER.unpack(await self._reader.readexactly(_HEADER.size))
            frame: tuple[Any, ...] = pickle.loads(await self._reader.readexactly(size))
        except (asyncio.IncompleteReadError, ConnectionError):
            return None
        return frame

    async def _read_answers(self) -> None:
        while True:
            frame = await self._read_frame()
            if frame is None:
                break
            future = self._pending.pop(frame[0], None)
            self.answered += 1
            if future is not None and not future.done():  # a cancelled one's is dropped
                future.set_result(frame[1:])
        if self._closing:
            self.failure = "the localizer process is stopped"
        else:
            code = self._process.exitcode if self._process is not None else None
            self.failure = f"the localizer process exited (exit code {code})"
            _log.error("%s", self.failure)
        pending, self._pending = self._pending, {}
        for future in pending.values():
            if not future.done():
                future.set_exception(InternalError(self.failure))

    def _network_for(self, request: LocalizeRequest | None) -> tuple[str, _Network] | None:
        """The network that answers ``request`` when the parent may prepare its map."""
        if request is None:
            return None
        name = request.options.model.value if request.options.model else self._default_model
        network = self._networks.get(name)
        m = request.map
        if network is None or len(network.channels) * m.height * m.width > PARENT_DECODE_MAX_CELLS:
            return None
        return name, network

    async def localize_json(
        self, body: bytes, request: LocalizeRequest | None = None
    ) -> tuple[bytes, str]:
        """The answer's JSON bytes and the model that answered; a ``ProblemError`` as in
        process (``run_localize``'s own). ``request`` is ``body`` validated (the route has
        it); without it only the child reads the body."""
        if self.failure is not None or self._writer is None:
            raise NotReady(self.failure or "the localizer process is not running")
        start = time.perf_counter()
        network = self._network_for(request)
        if network is None:
            frame = await self._call(_JSON + body)
        else:
            assert request is not None
            frame = await self._call(_NETWORK + _prepare(request, self._limits, *network))
            self.prepared += 1
        if frame[0] in ("ok", "heat") and len(frame) > 3:
            self.largest_stack = max(self.largest_stack, frame[3])
        if frame[0] == "ok":
            return frame[1], frame[2]
        if frame[0] == "heat":
            assert request is not None
            heat = np.frombuffer(frame[1], np.float32).reshape(request.map.height, -1)
            response = answer_heatmap(heat, request, frame[2], start)
            return response.model_dump_json().encode(), response.model
        _, slug, detail, *rest = frame
        errors = [FieldError(**e) for e in rest[0]] if rest and rest[0] is not None else None
        headers = rest[1] if len(rest) > 1 else None
        raise self._problems.get(slug, InternalError)(detail, errors=errors, headers=headers)

    async def _call(self, payload: bytes) -> tuple[Any, ...]:
        """Sends one request (its kind byte and bytes) and waits for its answer frame."""
        assert self._writer is not None
        future: asyncio.Future[tuple[Any, ...]] = asyncio.get_running_loop().create_future()
        self._sent += 1
        key = self._sent.to_bytes(_KEY, "big")
        self._pending[key] = future
        self._writer.write(_HEADER.pack(_KEY + len(payload)) + key + payload)
        try:
            return await future
        finally:
            self._pending.pop(key, None)

    async def aclose(self) -> None:
        self._closing = True
        if self._writer is not None:
            self._writer.close()
            with contextlib.suppress(Exception):
                await self._writer.wait_closed()
            self._writer = None
        if self._read_task is not None:
            with contextlib.suppress(Exception):
                await self._read_task
            self._read_task = None
        if self._process is not None:
            process, self._process = self._process, None
            await asyncio.to_thread(process.join, 10)
            if process.is_alive():
                process.kill()
                await asyncio.to_thread(process.join)

    def terminate(self) -> None:
        if self._process is not None and self._process.is_alive():
            self._process.terminate()


class ProcessLocalizer:
    """The service's localizer in child processes of its own (``THINKBOT_LOCALIZER_PROCESS``,
    on by default; ``THINKBOT_LOCALIZER_PROCESSES`` of them, 1 by default). ``await start()``
    once (returns when every child's models are loaded; raises with a child's reason when
    they fail), then ``await localize_json(body)`` per request from the event loop, which
    goes to the child with the fewest requests in flight; ``localize`` (the ``Localizer``
    protocol) is for other callers.

    Why more than one (issue 14): a child takes every request waiting in its pipe into one
    stacked forward (batch-invariant: each answer is the bytes it gets alone), so one child
    is the rate of that forward on one CPU; on a machine with CPUs to spare, more children
    answer more maps at once, and every answer is still the same bytes.
    """

    def __init__(self, config: LocalizerConfig, limits: Limits, processes: int = 1) -> None:
        if processes < 1:
            raise ValueError(f"processes must be >= 1, got {processes}")
        self.children = [_Child(config, limits) for _ in range(processes)]
        self._loop: asyncio.AbstractEventLoop | None = None

    @property
    def pid(self) -> int | None:
        """The first child's process id (None once stopped)."""
        return self.children[0].pid

    @property
    def pids(self) -> list[int]:
        return [pid for pid in (c.pid for c in self.children) if pid is not None]

    @property
    def failure(self) -> str | None:
        """Why a child stopped answering, once one has (then the service is not ready)."""
        return next((c.failure for c in self.children if c.failure is not None), None)

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        started = await asyncio.gather(*(c.start() for c in self.children), return_exceptions=True)
        failed = [r for r in started if isinstance(r, BaseException)]
        if failed:
            await self.aclose()
            raise failed[0]

    async def localize_json(
        self, body: bytes, request: LocalizeRequest | None = None
    ) -> tuple[bytes, str]:
        """The answer's JSON bytes and the model that answered; a ``ProblemError`` as in
        process (``run_localize``'s own). ``request``: ``body`` validated, when the caller has
        it (then a network's map is decoded here, see the module doc)."""
        failure = self.failure
        if failure is not None:
            raise NotReady(failure)
        child = min(self.children, key=lambda c: c.in_flight)
        return await child.localize_json(body, request)

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        """The ``Localizer`` protocol, from another thread than the event loop's (``grid`` is
        decoded again by the child from the request)."""
        if self._loop is None:
            raise RuntimeError("the localizer process is not started")
        body = request.model_dump_json(exclude_unset=True).encode()
        answer = asyncio.run_coroutine_threadsafe(self.localize_json(body, request), self._loop)
        return LocalizeResponse.model_validate_json(answer.result()[0])

    async def aclose(self) -> None:
        await asyncio.gather(*(c.aclose() for c in self.children))

    def close(self) -> None:
        """The ``Localizer`` protocol's close; the service calls ``aclose``."""
        for child in self.children:
            child.terminate()
