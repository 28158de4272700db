"""Layer 1, the wire: key expressions, message types, codecs and frame conversions.

Everything that crosses a process boundary is defined here, with the plumbing every process
shell shares (the bus seam, the inbox, the planning executor); it imports third-party code
only.
"""
