//! Teaching code, small enough to check by hand (docs/theory.md): the 1-D
//! mapping case with a picture per step, and the probability it rests on
//! (normal distributions, Bayes' rule, the binary Bayes filter of one cell),
//! which the simulator's beam model uses too.

pub mod one_d;
pub mod prob;
