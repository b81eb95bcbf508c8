//! Built-in demo target sequence (placeholder until filled in).
