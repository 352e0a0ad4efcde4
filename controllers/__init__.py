"""Controllers and their evolution: feed-forward and CTRNN networks, genomes, the GA, the
evaluation engines (numpy, fused numba, the driven plant) behind one ``Executor`` seam, the bundled
champions, and the LQR/LQG/EKF baselines.

It never imports ``hil``: the batched robot the driven plant scores on comes in through
``controllers.batched_robots``, where the bench registers its twin."""
