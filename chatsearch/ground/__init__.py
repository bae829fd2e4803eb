"""Run-time grounding: ``p(relation holds | x, landmark, map)``.

The grounders (``chance``, ``expert``, ``fplgn`` / ``clgn``), their stateless ops (``geometry``,
``semantics``, ``window``, ``dihedral``) and the networks with their weight metadata (``lgn``).
Nothing here imports the training lab (``chatsearch.lab``); importing the expert never imports
torch.
"""
