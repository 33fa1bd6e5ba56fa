"""Watch a live run as Foxglove does: connect to `xpdcs run --live` with the subprotocol
foxglove.websocket.v1, expect serverInfo and an advertisement of /joint_states, subscribe to
it, and receive message data (opcode 1) that decodes, with the descriptors the advertisement
carries, as xpdcs.JointStates.

usage: python3 live_view.py PORT
"""

import asyncio
import base64
import json
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


async def watch(port: int) -> None:
    uri = f"ws://127.0.0.1:{port}"
    for _ in range(100):  # the run may still be starting
        try:
            ws = await websockets.connect(uri, subprotocols=["foxglove.websocket.v1"])
            break
        except OSError:
            await asyncio.sleep(0.1)
    else:
        raise SystemExit(f"nothing serves {uri}")
    async with ws:
        assert ws.subprotocol == "foxglove.websocket.v1", ws.subprotocol
        seen: set[str] = set()
        channel = None
        while channel is None:
            frame = json.loads(await asyncio.wait_for(ws.recv(), 10))
            seen.add(frame["op"])
            if frame["op"] == "advertise":
                for c in frame["channels"]:
                    if c["topic"] == "/joint_states":
                        channel = c
        assert "serverInfo" in seen, seen
        assert channel["encoding"] == "protobuf" and channel["schemaName"] == "xpdcs.JointStates", channel
        descriptors = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for file in descriptors.file:
            pool.Add(file)
        JointStates = message_factory.GetMessageClass(pool.FindMessageTypeByName("xpdcs.JointStates"))
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel["id"]}]}))
        messages = 0
        while messages < 50:
            frame = await asyncio.wait_for(ws.recv(), 10)
            if isinstance(frame, bytes) and frame[0] == 1:
                subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                assert subscription == 7, subscription
                states = JointStates.FromString(frame[13:])
                assert len(states.name) == len(states.position) == len(states.error) > 0, states
                messages += 1
        # The run's end closes the connection cleanly: code 1000 with a reason.
        try:
            while True:
                await asyncio.wait_for(ws.recv(), 30)
        except websockets.ConnectionClosed:
            pass
        assert ws.close_code == 1000, (ws.close_code, ws.close_reason)
        print(
            f"live view: serverInfo, advertise, {messages} /joint_states messages on subscription 7, "
            f"the last of cycle {states.cycle} with joints {list(states.name)}; "
            f"closed {ws.close_code} '{ws.close_reason}'"
        )


if __name__ == "__main__":
    asyncio.run(watch(int(sys.argv[1])))
