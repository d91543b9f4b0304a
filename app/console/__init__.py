"""The browser lab console: a viser server over a running lab (``server.py``), its runner thread,
the commands browsers send, their access, and what each browser is shown."""
