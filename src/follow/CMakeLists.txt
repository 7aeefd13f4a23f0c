# follow: car-following geometry (39)-(43), phase-one feedforward, phase-two policy iteration
# (Algorithm 6), the follower controller and the daemon's platoon follower. The closed-loop
# simulator of §2.5 is an experiment (src/experiments).
adpilot_add_layer(follow
  SOURCES basis.cpp controller.cpp feedforward.cpp geometry.cpp path.cpp platoon.cpp
          policy_iteration.cpp
  LAYERS math model)
