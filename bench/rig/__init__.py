"""The one rig of the tests and the benchmarks: DECface's daemons started as a user starts them.

* :mod:`bench.rig.processes` — ``decface`` commands as child processes: one environment, one
  spawner, one wait for a daemon's ``listening on`` banner, one way to stop them; the server,
  ttsd and a face each started in one place (:func:`~bench.rig.processes.start_server`, ...).
* :mod:`bench.rig.system` — the running system of processes (audio server on the loopback
  device or a private PulseAudio, ttsd, a headless face): :class:`~bench.rig.system.System`.
* :mod:`bench.rig.daemons` — the audio server and ttsd in-process on trio (free ports; ttsd
  restarted on its port by ``restart_tts``), and a relay that records what a client sends.
* :mod:`bench.rig.pulse` — a private PulseAudio daemon with a null sink, and a timed capture of
  its monitor (a real-time sound card with no card).
"""
