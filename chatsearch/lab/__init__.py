"""The grounding lab: the simulated crowd, the curriculum data, training and Table I evaluation.

Never imported by the run-time path (``chatsearch.ground``, ``chatsearch.agent``, the chat).
"""
