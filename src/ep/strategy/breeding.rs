//! How the paper's and the null-space strategies draw an offspring ([`Breeding`]): eq. 11
//! or the CMA-ES, as the step size says.

use crate::ep::cma::Cma;
use crate::ep::interrupt::{Interrupt, Interrupted};
use crate::ep::mutation::Mutation;
use crate::ep::state::Core;

/// How the paper's and the null-space strategies draw an offspring.
#[derive(Debug, Clone)]
pub enum Breeding {
    /// Eq. 11: each offspring mutates one of the parents, as in the paper (no crossover).
    Fitness(Mutation),
    /// `self_adaptive`: every offspring is drawn from the CMA-ES, which learns from the
    /// ranks of each generation's offspring; the expanding population is the archive of
    /// the best strings.
    Cma(Box<Cma>),
}

impl Breeding {
    pub(super) fn initialised(&mut self, core: &mut Core) {
        match self {
            Breeding::Fitness(mutation) => {
                mutation.record_fitness(core.population.average_fitness());
            }
            Breeding::Cma(cma) => {
                // From the best initial string (for null_space usually the least-norm
                // balancing forces, string zero).
                let best = core.population.string(0).to_vec();
                cma.restart(&best, core.settings.mutation_scale);
            }
        }
    }

    /// A new load: eq. 11 forgets its fitness history; the CMA-ES restarts.
    pub(super) fn load_changed(&mut self, core: &mut Core, shift: f64) {
        match self {
            Breeding::Fitness(mutation) => {
                mutation.reset_history();
                mutation.record_fitness(core.population.average_fitness());
            }
            Breeding::Cma(cma) => {
                // The learned shape belongs to the old optimum's neighbourhood, elongated
                // along edges the new optimum may not share: start afresh from the best
                // string, with a step size of at least the distance the strings'
                // meaning moved.
                let best = core.population.string(0).to_vec();
                let sigma = cma.sigma.max(shift);
                cma.restart(&best, sigma);
            }
        }
    }

    /// The fitness history restarts (a new anchor changed every energy).
    pub(super) fn restart_history(&mut self, core: &Core) {
        if let Breeding::Fitness(mutation) = self {
            mutation.reset_history();
            mutation.record_fitness(core.population.average_fitness());
        }
    }

    /// One generation of the paper's and the null-space strategies: `population`
    /// offspring join the expanding population, whose worst half is eliminated when it
    /// reaches its ceiling.
    /// Interrupted, the generation is abandoned: the offspring evaluated so far stay in
    /// the re-sorted population, the CMA-ES forgets them.
    pub(super) fn breed(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
        mut evaluate: impl FnMut(&mut Core, usize),
    ) -> Result<(), Interrupted> {
        core.generation += 1;
        let previous_best = core.population.score(0).energy;
        let parents = core.settings.population.min(core.population.len());
        for offspring in 0..core.settings.population {
            if let Err(why) = interrupt.poll() {
                if let Breeding::Cma(cma) = self {
                    cma.discard();
                }
                core.population.sort();
                return Err(why);
            }
            if core.population.is_full() {
                // The expanding population at its ceiling: eliminate the worst half.
                core.population.sort();
                core.population.truncate(core.population.len() / 2);
            }
            match self {
                Breeding::Fitness(mutation) => {
                    let parent = offspring % parents;
                    mutation.mutate(
                        &mut core.rng,
                        core.population.string(parent),
                        &mut core.child,
                    );
                }
                Breeding::Cma(cma) => cma.sample(&mut core.rng, &mut core.child),
            }
            let child = &core.child;
            let index = core
                .population
                .push_with(|string| string.copy_from_slice(child));
            evaluate(core, index);
            if let Breeding::Cma(cma) = self {
                // The string as evaluated, i.e. after any pull inside (Lamarckian): the
                // CMA-ES learns where the strings really went.
                cma.record(
                    offspring,
                    core.population.string(index),
                    core.population.score(index).energy,
                );
            }
        }
        if let Breeding::Cma(cma) = self
            && let Err(why) = cma.update(interrupt)
        {
            core.population.sort();
            return Err(why);
        }
        let best = *core.population.score(0);
        if best.energy < previous_best {
            core.history.push(best.energy);
        }
        Ok(())
    }
}
