//! A synthetic scene renderer with ground truth: an articulated, textured figure over a
//! textured background, with sensor noise, brightness drift and a cast shadow.
