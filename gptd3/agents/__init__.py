"""Every stage-1 controller family and stage-2 formation method behind one table each; the learned ones
load trained policies.
"""
