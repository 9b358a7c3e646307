//! mes-sac's own tests: loss gradients, exact resumption, learning, errors.

mod epoch_end;
mod losses;
mod training;
mod warm_start;
