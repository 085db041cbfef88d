# The live graph `make demo` shows: a talker and a listener on /chatter.
args:
  - name: rate
    default: "20"
    description: messages per second
nodes:
  - executable: modelcap-talker
    name: talker
    parameters:
      rate_hz: $(arg rate)
      text: hello from modelcap
  - executable: modelcap-listener
    name: listener
    parameters:
      log_every: 20
