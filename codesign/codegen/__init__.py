"""C code generation: building and caching compiled CasADi functions, and `codesign codegen`."""
