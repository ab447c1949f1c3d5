"""C code from the symbolic model: CasADi's CodeGenerator plus a float-purity post-pass."""
