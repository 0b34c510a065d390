-- wrk script for bench/bench_load.py: POST one body, honour the 503s' Retry-After-Ms.
--
-- The issue's client waits the server's hint before retrying a 503 overloaded (our client
-- library does); hey resends at once. Here each response's Retry-After-Ms (else Retry-After
-- in seconds, else 0) is the delay() before that connection's next request.
-- bench_load runs wrk with one thread per connection (-t = -c): wrk's Lua state is per
-- thread, so response() and the delay() and request() after it belong to one connection.
--
-- Every response is recorded as "status latency_us" (the time from request() to
-- response(), a monotonic clock through LuaJIT's ffi) and done() writes them all to the file
-- named by WRK_OUT, one line each, so bench_load splits the latencies by status (wrk's own
-- summary mixes the 200s and the 503s).
--   WRK_BODY=body.json WRK_OUT=out.txt wrk -t64 -c64 -d10s -s bench/wrk_retry.lua URL

local ffi = require("ffi")
ffi.cdef([[
typedef struct { long tv_sec; long tv_nsec; } wrk_timespec;
int clock_gettime(int clk_id, wrk_timespec *tp);
]])
local CLOCK_MONOTONIC = 1
local ts = ffi.new("wrk_timespec")

local function now_us()
  ffi.C.clock_gettime(CLOCK_MONOTONIC, ts)
  return tonumber(ts.tv_sec) * 1000000 + tonumber(ts.tv_nsec) / 1000
end

local threads = {}

function setup(thread)
  table.insert(threads, thread)
end

function init(args)
  local f = assert(io.open(os.getenv("WRK_BODY"), "rb"))
  local body = f:read("*a")
  f:close()
  req = wrk.format("POST", nil, { ["Content-Type"] = "application/json" }, body)
  records = {}  -- "status latency_us" per response (a global: done() reads it per thread)
  started = 0
  wait_ms = 0
end

function request()
  started = now_us()
  return req
end

function delay()
  local ms = wait_ms
  wait_ms = 0
  return ms
end

function response(status, headers, body)
  records[#records + 1] = status .. " " .. math.floor(now_us() - started)
  if status == 503 then
    local ms = tonumber(headers["retry-after-ms"] or headers["Retry-After-Ms"] or "")
    if ms == nil then
      local s = tonumber(headers["retry-after"] or headers["Retry-After"] or "")
      ms = s and s * 1000 or 0
    end
    wait_ms = ms
  end
end

function done(summary, latency, requests)
  local out = assert(io.open(os.getenv("WRK_OUT"), "w"))
  local e = summary.errors
  out:write(string.format("errors %d %d %d %d\n", e.connect, e.read, e.write, e.timeout))
  for _, thread in ipairs(threads) do
    for _, line in ipairs(thread:get("records")) do
      out:write(line, "\n")
    end
  end
  out:close()
end
