//! The generator as a [`Source`] of the chain: the `truth` topic (port 0: the initial state,
//! then the state at the end of every IMU interval) and `imu/ideal` (port 1: the ideal IMU
//! sample of every interval, published first so that the IMU path starts at once).

use strapsim_protocol::{Either, ImuSample, Source, StageError, TruthSample};

use crate::TruthGenerator;

impl Source for TruthGenerator {
    type Out = Either<TruthSample, ImuSample>;

    fn start(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        emit(Either::First(self.initial()));
        Ok(())
    }

    fn step(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<bool, StageError> {
        match TruthGenerator::step(self)? {
            Some((imu, truth)) => {
                emit(Either::Second(imu));
                emit(Either::First(truth));
                Ok(true)
            }
            None => Ok(false),
        }
    }
}
