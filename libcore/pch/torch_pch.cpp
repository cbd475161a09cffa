// Compiled once to produce the precompiled <torch/torch.h> that every torch module and torch test
// reuses (a torch header parse costs ~20 s; one PCH instead of one per target).
