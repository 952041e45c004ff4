"""The drive link: the drive's cycle (stream the setpoints, sync, hand back what came of it)
and where it runs. ``Cycle`` is the tick (cycle.py); ``ProcessLink`` runs it in a process of
its own, the console's default (process_link.py, serve.py); ``LocalLink`` in the
dispatcher's thread (local.py). What crosses the process boundary is in messages.py; the
dispatcher sees either through ``Link`` (protocol.py). docs/drive.md says why."""
