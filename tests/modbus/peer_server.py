#!/usr/bin/python3
"""Independent Modbus peer for the vibfuse modbus tests: a pymodbus (Debian python3-pymodbus
3.0.x) server, TCP or RTU, serving a known layout. Values are encoded with Python's struct module,
never with vibfuse code, so the C++ tests check the plugin against an independent encoder.

Layout (holding and input registers hold the same data; 0-based addresses):
  100 + 2*(4*t + o)   static value of type t, order o (t: int16 uint16 int32 uint32 float32;
                      o: ABCD CDAB BADC DCBA): -12345, 54321, -123456789, 3000000000, -1234.5
  200..201            float32 ABCD NaN;  202..203 float32 ABCD +inf
  300..301            the live waveform: float32 ABCD raw value of the newest sample (counter-1)
  B = 1000*(b+1)      block b: B..B+1 sample counter as uint32 ABCD; B+2 .. window of the latest
                      N samples, oldest first (slot k holds sample counter - N + k); right after
                      the window (B + 2 + N*words) the same counter as uint16.
                      Blocks b: float32 CDAB, int16 ABCD, uint32 DCBA, int32 BADC.
  With --tacho-hz F, a keyphasor on the same sample clock: pulse j at sample index round(j * S),
  S = rate / F samples per revolution, n = the pulses so far (those at index < counter):
  5000                the pulse counter as uint16 (n - 1 + --tacho-counter-offset, wrapping),
                      5001..5002 the sample index of its last increment as uint32 ABCD
                      (the pulse-counter format; --tacho-reverse-after T steps it back by 3
                      once, T s after the start)
  5100..5101          pulse-time block: n as uint32 ABCD; 5102.. the times (uint32 ABCD) of the
                      latest 8 pulses, oldest first (slot k holds pulse n - 8 + k)
  Registers from 6000 on do not exist (illegal data address).
Sample i has w(i) = ((37 i) mod 2001) - 1000 and raw value per type: int16 w; uint16 w + 1000;
int32 100000 w; uint32 100000 (w + 1000) + 7; float32 w / 8 (exact in binary).
The counter is floor((time.time() - epoch) * rate), so a restarted server carries on as a DAQ
whose acquisition kept running while its Modbus interface was down.
Prints "READY <port>" (TCP) or "READY <device>" (RTU) on stdout once serving.
"""
import argparse
import asyncio
import logging
import math
import struct
import sys
import time

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server.async_io import ModbusSerialServer, ModbusTcpServer
from pymodbus.transaction import ModbusRtuFramer, ModbusSocketFramer

TYPES = ["int16", "uint16", "int32", "uint32", "float32"]
ORDERS = ["ABCD", "CDAB", "BADC", "DCBA"]
FORMATS = {"int16": ">h", "uint16": ">H", "int32": ">i", "uint32": ">I", "float32": ">f"}
PERMUTE4 = {"ABCD": (0, 1, 2, 3), "CDAB": (2, 3, 0, 1), "BADC": (1, 0, 3, 2), "DCBA": (3, 2, 1, 0)}
PERMUTE2 = {"ABCD": (0, 1), "CDAB": (0, 1), "BADC": (1, 0), "DCBA": (1, 0)}
STATIC = {"int16": -12345, "uint16": 54321, "int32": -123456789, "uint32": 3000000000,
          "float32": -1234.5}
BLOCKS = [("float32", "CDAB"), ("int16", "ABCD"), ("uint32", "DCBA"), ("int32", "BADC")]
SIZE = 6000
PERIOD = 2001


def encode(type_name, order, value):
    be = struct.pack(FORMATS[type_name], value)
    perm = PERMUTE4[order] if len(be) == 4 else PERMUTE2[order]
    wire = bytes(be[i] for i in perm)
    return list(struct.unpack(">%dH" % (len(wire) // 2), wire))


def raw(type_name, i):
    w = ((37 * i) % PERIOD) - 1000
    return {"int16": w, "uint16": w + 1000, "int32": 100000 * w,
            "uint32": 100000 * (w + 1000) + 7, "float32": w / 8.0}[type_name]


class Device:
    """The register image; updated from the event loop, so requests always see a consistent
    counter and window (asyncio runs one callback at a time)."""

    def __init__(self, args):
        self.args = args
        self.block = ModbusSequentialDataBlock(0, [0] * SIZE)
        for t, type_name in enumerate(TYPES):
            for o, order in enumerate(ORDERS):
                self.block.setValues(100 + 2 * (4 * t + o), encode(type_name, order, STATIC[type_name]))
        self.block.setValues(200, encode("float32", "ABCD", math.nan))
        self.block.setValues(202, encode("float32", "ABCD", math.inf))
        # Sample i's registers depend on i mod PERIOD only: tabulate once.
        self.tables = [[encode(t, o, raw(t, k)) for k in range(PERIOD)] for t, o in BLOCKS]
        self.last = None
        self.started = time.time()
        self.reversed = 0

    def update(self):
        n = self.args.block
        c = int((time.time() - self.args.epoch) * self.args.rate)
        if c == self.last or c < n:
            return
        self.last = c
        for b, table in enumerate(self.tables):
            base = 1000 * (b + 1)
            window = [w for i in range(c - n, c) for w in table[i % PERIOD]]
            self.block.setValues(base, encode("uint32", "ABCD", c & 0xFFFFFFFF))
            self.block.setValues(base + 2, window)
            self.block.setValues(base + 2 + len(window), [c & 0xFFFF])
        self.block.setValues(300, encode("float32", "ABCD", raw("float32", c - 1)))
        if self.args.tacho_hz > 0:
            self.update_tacho(c)

    def update_tacho(self, c):
        spr = self.args.rate / self.args.tacho_hz
        n = int(math.floor((c - 1) / spr)) + 1  # pulses at round(j * spr) < c, j = 0 .. n-1
        if n < 8:
            return
        at = lambda j: int(round(j * spr)) & 0xFFFFFFFF
        rev = self.args.tacho_reverse_after
        if rev is not None and not self.reversed and time.time() - self.started >= rev:
            self.reversed = 3
        count = (n - 1 + self.args.tacho_counter_offset - self.reversed) & 0xFFFF
        self.block.setValues(5000, [count] + encode("uint32", "ABCD", at(n - 1)))
        times = [w for j in range(n - 8, n) for w in encode("uint32", "ABCD", at(j))]
        self.block.setValues(5100, encode("uint32", "ABCD", n & 0xFFFFFFFF) + times)

    async def run(self):
        while True:
            self.update()
            await asyncio.sleep(0.004)


async def main():
    p = argparse.ArgumentParser()
    p.add_argument("--tcp-port", type=int)
    p.add_argument("--rtu")
    p.add_argument("--baud", type=int, default=19200)
    p.add_argument("--parity", default="E")
    p.add_argument("--rate", type=float, default=200.0, help="block-mode sample rate, Hz")
    p.add_argument("--block", type=int, default=64, help="samples in each block window")
    p.add_argument("--epoch", type=float, default=None, help="time.time() of sample 0")
    p.add_argument("--tacho-hz", type=float, default=0.0, help="keyphasor shaft speed, Hz")
    p.add_argument("--tacho-counter-offset", type=int, default=0,
                   help="added to the uint16 pulse counter (a start near 65535 wraps soon)")
    p.add_argument("--tacho-reverse-after", type=float, default=None,
                   help="s after the start at which the pulse counter steps back by 3, once")
    args = p.parse_args()
    if args.epoch is None:
        args.epoch = time.time() - 100.0
    logging.basicConfig(level=logging.CRITICAL)
    dev = Device(args)
    dev.update()
    store = ModbusSlaveContext(hr=dev.block, ir=dev.block, zero_mode=True)
    context = ModbusServerContext(slaves=store, single=True)
    updater = asyncio.create_task(dev.run())
    if args.rtu:
        server = ModbusSerialServer(context, framer=ModbusRtuFramer, port=args.rtu,
                                    baudrate=args.baud, parity=args.parity, bytesize=8,
                                    stopbits=1, timeout=0.05)
        await server.start()
        if server.transport is None:  # pymodbus 3.0 logs open errors at debug level only
            sys.exit("cannot open %s with %d-%s-8-1 (a pty takes no parity: use N)"
                     % (args.rtu, args.baud, args.parity))
        print("READY", args.rtu, flush=True)
        await updater
    else:
        server = ModbusTcpServer(context, framer=ModbusSocketFramer,
                                 address=("127.0.0.1", args.tcp_port or 0),
                                 allow_reuse_address=True)
        serving = asyncio.create_task(server.serve_forever())
        await server.serving
        port = server.server.sockets[0].getsockname()[1]
        print("READY", port, flush=True)
        await asyncio.gather(serving, updater)


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        sys.exit(0)
