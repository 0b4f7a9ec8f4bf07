"""The worlds: each a pure functional core (jit/vmap-able) plus a Gymnasium face."""
