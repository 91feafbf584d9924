"""Controller families: each composes the shared blocks with its own auxiliary
system.  `compose.compose` picks the family from the model's auxiliary system.

sliding_mode    chapter 3: output feedback, sliding-mode auxiliary system (3.8)
state_feedback  chapter 2: full state, auxiliary system (2.23), law (2.26)
model_free      chapter 4: sigmoid network (4.16) learnt by the auxiliary system (4.13)
"""
