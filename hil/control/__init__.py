"""The control API of a running daemon (docs/control.md): HTTP and WebSocket on a thread of its own, the
commands it queues and the bench's loop applies once per CAN cycle, stimuli, captures and the live view.

Rooms: `variables`, `stimuli` and `capture` are plain data and functions; `live` is the loop's side (it
alone touches the bench, from BenchCore.cycle_hooks); `server` is the API's thread (aiohttp). The runtime
does not import this package: the command line hands a `server.Control` to the session as an attachment.
"""
