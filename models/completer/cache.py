"""An LRU cache of identical requests, so an episode does not pay twice for one question."""

from __future__ import annotations

from collections import OrderedDict

from thinkbot.client.schema import CompleteRequest, CompleteResponse


class ResponseCache:
    """Maps a request (with its resolved backend) to the answer; ``size`` 0 disables it."""

    def __init__(self, size: int) -> None:
        if size < 0:
            raise ValueError(f"cache size must be >= 0, got {size}")
        self.size = size
        self._items: OrderedDict[str, CompleteResponse] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(request: CompleteRequest, backend: str) -> str:
        # The canonical JSON of the request: field order is fixed by the model, so two
        # equal requests give the same key.
        return backend + "\x00" + request.model_dump_json()

    def get(self, key: str) -> CompleteResponse | None:
        if not self.size:
            return None
        found = self._items.get(key)
        if found is None:
            self.misses += 1
            return None
        self._items.move_to_end(key)
        self.hits += 1
        return found

    def put(self, key: str, response: CompleteResponse) -> None:
        if not self.size:
            return
        self._items[key] = response
        self._items.move_to_end(key)
        while len(self._items) > self.size:
            self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)
