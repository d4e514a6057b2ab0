"""The lab of arms: an MQTT bridge inside each pendant (state, events, commands) and the lab
server that shows every arm on one page (``armpendant lab``). See docs/lab.md."""
