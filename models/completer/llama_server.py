"""llama-cpp-python's OpenAI-compatible server, with grammars checked the way llama.cpp's own
server checks them.

    python -m thinkbot.models.completer.llama_server --model <gguf> --host 127.0.0.1 --port 8080

Every argument is llama-cpp-python's (``python -m llama_cpp.server --help``). Why: its
sampler applies a JSON-schema grammar to the whole vocabulary before picking each token,
which costs 0.85-1.7 s per token for SmolLM2's 49k-token vocabulary on this CPU (measured
with a four-rule grammar), so a schema-constrained answer takes a minute. llama.cpp's C++
server instead picks the token first and consults the grammar only when that token is
not allowed. This module does the same for greedy decoding (temperature 0, no penalties):
the first token, in descending logit order, that the grammar accepts is the argmax over
the tokens the grammar allows, so the answer is the same token for token, only without
scoring 49k candidates at every step. Any other sampling setting keeps the library's path.
"""

from __future__ import annotations

import ctypes
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from thinkbot.models.completer.llama_cpp_check import explain_exit

_CHUNKS = (1, 64, 2048)  # candidates checked per round, in descending logit order


class _LazyGrammar:
    """Greedy sampling under a grammar, checking the best candidates first."""

    def __init__(self, llama_cpp: Any, vocab: Any, grammar: Any, n_vocab: int, chain: Any):
        self._lib = llama_cpp
        self._n_vocab = n_vocab
        self._chain = chain  # the library's chain (unused for sampling; closed with us)
        self._grammar = llama_cpp.llama_sampler_init_grammar(
            vocab, grammar._grammar.encode("utf-8"), grammar._root.encode("utf-8")
        )
        if not self._grammar:
            raise ValueError("llama.cpp could not parse the grammar")

    def _first_allowed(self, ids: np.ndarray, logits: np.ndarray) -> int | None:
        lib = self._lib
        data = (lib.llama_token_data * len(ids))()
        view = np.ctypeslib.as_array(data)
        view["id"], view["logit"], view["p"] = ids, logits[ids], 0.0
        arr = lib.llama_token_data_array(data=data, size=len(ids), selected=-1, sorted=False)
        lib.llama_sampler_apply(self._grammar, ctypes.byref(arr))
        allowed = np.flatnonzero(np.isfinite(view["logit"]))
        return int(view["id"][allowed[0]]) if allowed.size else None

    def sample(self, ctx: Any, idx: int) -> int:
        ptr = self._lib.llama_get_logits_ith(ctx.ctx, idx)
        logits = np.ctypeslib.as_array(ptr, shape=(self._n_vocab,)).copy()
        order = np.argsort(-logits, kind="stable")  # ties: lowest id first, as greedy does
        start = 0
        for end in (*_CHUNKS, self._n_vocab):
            token = self._first_allowed(order[start:end], logits)
            if token is not None:
                self._lib.llama_sampler_accept(self._grammar, token)
                return token
            start = end
        raise RuntimeError("the grammar allows no token")

    def close(self) -> None:
        if self._grammar:
            self._lib.llama_sampler_free(self._grammar)
            self._grammar = None
        self._chain.close()

    def __del__(self) -> None:
        self.close()


def install() -> bool:
    """Patches ``llama_cpp.Llama`` in this process; False if its internals are not as expected."""
    import llama_cpp
    from llama_cpp import llama as llama_mod

    cls = llama_mod.Llama
    original = getattr(cls, "_init_sampler", None)
    if original is None or not hasattr(llama_cpp, "llama_sampler_init_grammar"):
        return False

    def init_sampler(self: Any, *args: Any, **kw: Any) -> Any:
        grammar = kw.get("grammar")
        greedy = (
            kw.get("temp", 0.8) == 0.0
            and kw.get("repeat_penalty", 1.0) == 1.0
            and kw.get("frequency_penalty", 0.0) == 0.0
            and kw.get("presence_penalty", 0.0) == 0.0
            and kw.get("logits_processor") is None
            and kw.get("mirostat_mode", 0) == 0
        )
        if grammar is None or args or not greedy:
            return original(self, *args, **kw)
        chain = original(self, **{**kw, "grammar": None})
        return _LazyGrammar(llama_cpp, self._model.vocab, grammar, self._n_vocab, chain)

    cls._init_sampler = init_sampler  # type: ignore[method-assign]
    return True


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(
    gguf: Path, log: Path, threads: int = 1, n_ctx: int = 4096, ready_s: float = 180.0
) -> tuple[subprocess.Popen[bytes], str]:
    """This server on a free 127.0.0.1 port, logging to ``log``; (process, base URL).

    For benchmarks and tests: the caller terminates the process. Raises RuntimeError when
    the server exits or is not ready within ``ready_s``.
    """
    port = free_port()
    cmd = [sys.executable, "-m", __name__, "--model", str(gguf), "--host", "127.0.0.1"]
    cmd += ["--port", str(port), "--n_ctx", str(n_ctx)]
    cmd += ["--n_threads", str(threads), "--n_threads_batch", str(threads)]
    with log.open("wb") as sink:  # a file, not a pipe that would fill and block the server
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}/v1"
    deadline = time.monotonic() + ready_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:  # explain_exit names the fix for a bad build
            why = explain_exit(proc.returncode, log.read_text(errors="replace"), sys.executable)
            raise RuntimeError(f"{why}\nlog: {log}")
        try:
            if httpx.get(f"{base}/models", timeout=2).status_code == 200:
                return proc, base
        except httpx.HTTPError:
            pass
        time.sleep(0.5)
    proc.kill()
    raise RuntimeError(f"llama.cpp server not ready within {ready_s:g} s (log: {log})")


def main() -> None:
    if not install():
        print("llama_server: llama-cpp-python internals changed; grammars run unpatched")
    import runpy

    sys.argv[0] = "llama_cpp.server"
    runpy.run_module("llama_cpp.server", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
