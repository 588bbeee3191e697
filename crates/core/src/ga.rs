//! RM-GA, the real-time multi-step genetic algorithm (section 4.3.1, Fig. 6).
//!
//! A *chromosome* is a 72-bit string (Fig. 5): six 12-bit *genes* for x, y, z,
//! ε1, ε2, ε3, each decoded linearly over its interval of the [`SearchSpace`]
//! ([`decode`], [`encode`]: the space is the optimiser's, its quantisation RM-GA's)
//! (Gray-coded by default, see [`GeneCoding`]). With population `P`, selection
//! rate `s` and mutation rate `m`, one *generation* on a frame's fitness does:
//!
//! 1. **Ranking** of the population by fitness, best first.
//! 2. **Selection**: the best `S = round(s · P)` chromosomes (at least one)
//!    are selected to reproduce; they, and only they, form the next
//!    generation's top `S` places. This is the paper's "selection rate: the
//!    share of chromosomes reproduced to form the next generation".
//! 3. **Elitist preservation**: the best chromosome takes the first place
//!    unchanged, so the best fitness on a frame never decreases.
//! 4. **Two-point crossover** makes the other `S − 1` places: two distinct
//!    selected parents, two cut points uniform over the 71 gaps of the string,
//!    the segment between them exchanged.
//! 5. **Mutation** of the crossover progeny: `m · P` of them on average (the
//!    paper's "mutation rate: the share of chromosomes whose bits are randomly
//!    changed") get `mutation_bits` distinct random bits flipped.
//! 6. The remaining `P − S` places receive **new random chromosomes**: the
//!    bottom genes that the paper shows spread over the whole search area
//!    (Figs. 21–23), so that the search does not miss a marker that moves.
//!
//! Every place but the elite's is new, so a generation costs `P − 1` fitness
//! evaluations (the elite's fitness on the same images is known). On a new
//! frame the whole kept population is re-evaluated ([`Solver::rescore`]) and
//! evolution continues from it: that is what makes the GA *real-time multi-step*.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::error::ConfigError;
use crate::geometry::PoseParams;
use crate::optim::{Candidate, Interval, Objective, SearchSpace, Solver};

/// Bits per gene.
pub const GENE_BITS: u32 = 12;
/// Genes per chromosome: x, y, z, ε1, ε2, ε3.
pub const GENES: usize = 6;
const GENE_MAX: u32 = (1 << GENE_BITS) - 1;

/// A 72-bit chromosome. String position 0 is the most significant bit of the
/// x gene; position 71 the least significant bit of ε3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Chromosome(u128);

impl Chromosome {
    /// Length of the bit string.
    pub const BITS: u32 = GENE_BITS * GENES as u32;
    const MASK: u128 = (1u128 << Self::BITS) - 1;

    /// The chromosome with these six 12-bit genes (higher bits ignored).
    pub fn from_genes(genes: [u16; GENES]) -> Self {
        let mut bits = 0u128;
        for g in genes {
            bits = (bits << GENE_BITS) | (g as u128 & GENE_MAX as u128);
        }
        Chromosome(bits)
    }

    /// Gene `k` (0 = x … 5 = ε3).
    pub fn gene(&self, k: usize) -> u16 {
        ((self.0 >> (GENE_BITS as usize * (GENES - 1 - k))) & GENE_MAX as u128) as u16
    }

    /// All six genes.
    pub fn genes(&self) -> [u16; GENES] {
        std::array::from_fn(|k| self.gene(k))
    }

    /// The bit at string position `i` (0..72).
    pub fn bit(&self, i: u32) -> bool {
        (self.0 >> (Self::BITS - 1 - i)) & 1 == 1
    }

    fn random(rng: &mut Pcg64Mcg) -> Self {
        Chromosome(rng.random::<u128>() & Self::MASK)
    }

    fn flip(&mut self, i: u32) {
        self.0 ^= 1u128 << (Self::BITS - 1 - i);
    }

    /// Two-point crossover: the string positions `[cut1, cut2)` exchanged.
    pub fn crossover(
        a: Chromosome,
        b: Chromosome,
        cut1: u32,
        cut2: u32,
    ) -> (Chromosome, Chromosome) {
        debug_assert!(cut1 < cut2 && cut2 <= Self::BITS);
        let len = cut2 - cut1;
        let mask = ((1u128 << len) - 1) << (Self::BITS - cut2);
        (
            Chromosome((a.0 & !mask) | (b.0 & mask)),
            Chromosome((b.0 & !mask) | (a.0 & mask)),
        )
    }
}

/// How a gene's 12 bits map to its integer code `0..=4095`, which is then
/// decoded linearly over the gene's interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GeneCoding {
    /// Reflected Gray code: neighbouring codes differ in one bit, so that a
    /// single bit flip can always take one step (no Hamming cliffs such as
    /// 0111 → 1000). seadock's default.
    #[default]
    Gray,
    /// Plain binary.
    Binary,
}

impl GeneCoding {
    fn to_code(self, bits: u16) -> u16 {
        match self {
            GeneCoding::Binary => bits,
            GeneCoding::Gray => {
                let mut b = bits;
                b ^= b >> 1;
                b ^= b >> 2;
                b ^= b >> 4;
                b ^= b >> 8;
                b
            }
        }
    }

    fn to_bits(self, code: u16) -> u16 {
        match self {
            GeneCoding::Binary => code,
            GeneCoding::Gray => code ^ (code >> 1),
        }
    }
}

/// The 12-bit quantisation of the search space: gene code `0..=4095` decoded
/// linearly over each interval of φ.
fn decode_gene(iv: &Interval, code: u16) -> f64 {
    iv.lo + (iv.hi - iv.lo) * code as f64 / GENE_MAX as f64
}

fn encode_gene(iv: &Interval, value: f64) -> u16 {
    let t = ((value - iv.lo) / (iv.hi - iv.lo)).clamp(0.0, 1.0);
    (t * GENE_MAX as f64).round() as u16
}

/// The step between neighbouring gene codes on an interval: RM-GA's
/// resolution of that pose parameter (Table 2's x range: 0.195 mm).
pub fn resolution(iv: &Interval) -> f64 {
    (iv.hi - iv.lo) / GENE_MAX as f64
}

/// The pose a chromosome stands for in `space`.
#[inline]
pub fn decode(space: &SearchSpace, c: Chromosome, coding: GeneCoding) -> PoseParams {
    let g = c.genes().map(|bits| coding.to_code(bits));
    PoseParams {
        position_mm: [
            decode_gene(&space.x_mm, g[0]),
            decode_gene(&space.y_mm, g[1]),
            decode_gene(&space.z_mm, g[2]),
        ],
        epsilon: [
            decode_gene(&space.e1, g[3]),
            decode_gene(&space.e2, g[4]),
            decode_gene(&space.e3, g[5]),
        ],
    }
}

/// The chromosome nearest to a pose (clamped into `space`).
pub fn encode(space: &SearchSpace, phi: &PoseParams, coding: GeneCoding) -> Chromosome {
    let codes = [
        encode_gene(&space.x_mm, phi.position_mm[0]),
        encode_gene(&space.y_mm, phi.position_mm[1]),
        encode_gene(&space.z_mm, phi.position_mm[2]),
        encode_gene(&space.e1, phi.epsilon[0]),
        encode_gene(&space.e2, phi.epsilon[1]),
        encode_gene(&space.e3, phi.epsilon[2]),
    ];
    Chromosome::from_genes(codes.map(|c| coding.to_bits(c)))
}

/// RM-GA's parameters; the defaults are the paper's optimum (Table 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaParams {
    /// Chromosomes in the population.
    pub population: usize,
    /// Share of the ranked population selected to reproduce into the next
    /// generation, in (0, 1].
    pub selection_rate: f64,
    /// Share of the population, taken from the crossover progeny, whose bits
    /// are randomly changed each generation, in [0, 1].
    pub mutation_rate: f64,
    /// Bits flipped in a mutated chromosome, 1..=72 (the paper does not say;
    /// 3 converged fastest from a random population in our measurements).
    pub mutation_bits: u32,
    /// How gene bits map to codes.
    pub coding: GeneCoding,
}

impl Default for GaParams {
    fn default() -> Self {
        GaParams {
            population: 40,
            selection_rate: 0.6,
            mutation_rate: 0.1,
            mutation_bits: 3,
            coding: GeneCoding::Gray,
        }
    }
}

impl GaParams {
    /// The populations RM-GA accepts: two parents at least, and few enough
    /// that a generation stays well within a control period.
    pub const POPULATIONS: std::ops::RangeInclusive<usize> = 2..=100_000;

    /// Checks the ranges, naming the offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !Self::POPULATIONS.contains(&self.population) {
            return Err(ConfigError::new(
                "ga.population",
                format!(
                    "must be {}..={}, got {}",
                    Self::POPULATIONS.start(),
                    Self::POPULATIONS.end(),
                    self.population
                ),
            ));
        }
        if !(self.selection_rate.is_finite()
            && self.selection_rate > 0.0
            && self.selection_rate <= 1.0)
        {
            return Err(ConfigError::new(
                "ga.selection_rate",
                format!("must be in (0, 1], got {}", self.selection_rate),
            ));
        }
        if !(self.mutation_rate.is_finite() && (0.0..=1.0).contains(&self.mutation_rate)) {
            return Err(ConfigError::new(
                "ga.mutation_rate",
                format!("must be in [0, 1], got {}", self.mutation_rate),
            ));
        }
        if !(1..=Chromosome::BITS).contains(&self.mutation_bits) {
            return Err(ConfigError::new(
                "ga.mutation_bits",
                format!("must be 1..=72, got {}", self.mutation_bits),
            ));
        }
        Ok(())
    }

    /// How many chromosomes selection keeps.
    pub fn selected(&self) -> usize {
        ((self.selection_rate * self.population as f64).round() as usize).clamp(1, self.population)
    }
}

/// A chromosome with its fitness on the current frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Individual {
    /// The chromosome.
    pub chromosome: Chromosome,
    /// Its fitness (meaningful when `evaluated`).
    pub fitness: f64,
    evaluated: bool,
}

impl Individual {
    fn new(chromosome: Chromosome) -> Self {
        Individual {
            chromosome,
            fitness: f64::NEG_INFINITY,
            evaluated: false,
        }
    }
}

/// The RM-GA solver: a population that persists across frames.
#[derive(Debug, Clone)]
pub struct RmGa {
    params: GaParams,
    space: SearchSpace,
    rng: Pcg64Mcg,
    population: Vec<Individual>,
    next: Vec<Individual>,
    generations: u64,
    evaluations: u64,
}

impl RmGa {
    /// A random initial population (Fig. 6b, first step), drawn from `seed`.
    pub fn new(params: GaParams, space: SearchSpace, seed: u64) -> Result<Self, ConfigError> {
        params.validate()?;
        space.validate()?;
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let population = (0..params.population)
            .map(|_| Individual::new(Chromosome::random(&mut rng)))
            .collect();
        Ok(RmGa {
            params,
            space,
            rng,
            population,
            next: Vec::with_capacity(params.population),
            generations: 0,
            evaluations: 0,
        })
    }

    /// The population, best first once evaluated.
    pub fn population(&self) -> &[Individual] {
        &self.population
    }

    /// The pose of a chromosome under this solver's space and coding.
    pub fn decode(&self, c: Chromosome) -> PoseParams {
        decode(&self.space, c, self.params.coding)
    }

    /// The search space.
    pub fn space(&self) -> &SearchSpace {
        &self.space
    }

    fn evaluate_pending<O: Objective + ?Sized>(&mut self, objective: &O) {
        for ind in self.population.iter_mut().filter(|i| !i.evaluated) {
            ind.fitness =
                objective.fitness(&decode(&self.space, ind.chromosome, self.params.coding));
            ind.evaluated = true;
            self.evaluations += 1;
        }
        // Stable, so equal fitness keeps its order and runs stay reproducible.
        self.population
            .sort_by(|a, b| b.fitness.total_cmp(&a.fitness));
    }

    /// `ind` as a pose and its fitness.
    fn candidate(&self, ind: &Individual) -> Candidate {
        Candidate {
            params: self.decode(ind.chromosome),
            fitness: ind.fitness,
        }
    }

    /// How many of `progeny` to mutate this generation: `m · P` rounded down
    /// or up at random so that its expectation is exactly `m · P`.
    fn mutant_count(&mut self, progeny: usize) -> usize {
        let x = self.params.mutation_rate * self.params.population as f64;
        let whole = x.floor();
        (whole as usize + (self.rng.random::<f64>() < x - whole) as usize).min(progeny)
    }

    fn mutate(&mut self, c: &mut Chromosome) {
        let bits = self.params.mutation_bits;
        let mut flipped = 0u128;
        while flipped.count_ones() < bits {
            let i = self.rng.random_range(0..Chromosome::BITS);
            if flipped >> i & 1 == 0 {
                flipped |= 1 << i;
                c.flip(i);
            }
        }
    }
}

impl Solver for RmGa {
    fn rescore<O: Objective + ?Sized>(&mut self, objective: &O) {
        for ind in &mut self.population {
            ind.evaluated = false;
        }
        self.evaluate_pending(objective);
    }

    fn step<O: Objective + ?Sized>(&mut self, objective: &O) {
        self.evaluate_pending(objective);
        let n = self.params.population;
        let selected = self.params.selected();
        let mut next = std::mem::take(&mut self.next);
        next.clear();
        next.push(self.population[0]);
        while next.len() < selected {
            let (a, b) = if selected >= 2 {
                let i = self.rng.random_range(0..selected);
                let mut j = self.rng.random_range(0..selected - 1);
                if j >= i {
                    j += 1;
                }
                (i, j)
            } else {
                (0, 0)
            };
            let cut1 = self.rng.random_range(1..Chromosome::BITS);
            let mut cut2 = self.rng.random_range(1..Chromosome::BITS - 1);
            if cut2 >= cut1 {
                cut2 += 1;
            }
            let (lo, hi) = (cut1.min(cut2), cut1.max(cut2));
            let (pa, pb) = (self.population[a].chromosome, self.population[b].chromosome);
            let (c1, c2) = Chromosome::crossover(pa, pb, lo, hi);
            for chromosome in [c1, c2].into_iter().take(selected - next.len()) {
                next.push(Individual::new(chromosome));
            }
        }
        let progeny = selected - 1;
        let mutants = self.mutant_count(progeny);
        for k in 0..mutants {
            // A partial Fisher–Yates shuffle picks distinct progeny.
            let pick = 1 + k + self.rng.random_range(0..progeny - k);
            next.swap(1 + k, pick);
            let mut c = next[1 + k].chromosome;
            self.mutate(&mut c);
            next[1 + k] = Individual::new(c);
        }
        while next.len() < n {
            next.push(Individual::new(Chromosome::random(&mut self.rng)));
        }
        self.next = std::mem::replace(&mut self.population, next);
        self.evaluate_pending(objective);
        self.generations += 1;
    }

    fn seed(&mut self, phi: &PoseParams) {
        let chromosome = encode(&self.space, phi, self.params.coding);
        // The worst place not taken by an earlier seed still to be scored
        // (the population is ranked, so those are at the bottom); the elite
        // is kept.
        let n = self.population.len();
        if let Some(slot) = (1..n).rev().find(|&i| self.population[i].evaluated) {
            self.population[slot] = Individual::new(chromosome);
        }
    }

    fn best(&self) -> Candidate {
        self.candidate(&self.population[0])
    }

    fn best_where(&self, mut accept: impl FnMut(&PoseParams) -> bool) -> Option<Candidate> {
        // The population is ranked by fitness; genes still to be scored (a
        // seed) have none yet.
        self.population
            .iter()
            .filter(|ind| ind.evaluated)
            .map(|ind| self.candidate(ind))
            .find(|c| accept(&c.params))
    }

    fn evaluations(&self) -> u64 {
        self.evaluations
    }

    fn iterations(&self) -> u64 {
        self.generations
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn genes_round_trip_and_lie_where_fig5_puts_them() {
        let c = Chromosome::from_genes([0xabc, 0x123, 0xfff, 0x000, 0x800, 0x001]);
        assert_eq!(c.genes(), [0xabc, 0x123, 0xfff, 0x000, 0x800, 0x001]);
        // String position 0 is the top bit of x (0xabc = 1010…).
        assert!(c.bit(0) && !c.bit(1) && c.bit(2));
        // Position 71 is the bottom bit of ε3.
        assert!(c.bit(71) && !c.bit(70));
    }

    #[test]
    fn two_point_crossover_exchanges_the_middle_segment() {
        let a = Chromosome(Chromosome::MASK);
        let b = Chromosome(0);
        let (c, d) = Chromosome::crossover(a, b, 10, 20);
        for i in 0..72 {
            let middle = (10..20).contains(&i);
            assert_eq!(c.bit(i), !middle, "bit {i}");
            assert_eq!(d.bit(i), middle, "bit {i}");
        }
    }

    #[test]
    fn decoding_is_linear_over_the_search_space() {
        let s = SearchSpace::default();
        let b = GeneCoding::Binary;
        let lo = decode(&s, Chromosome::from_genes([0; 6]), b);
        let hi = decode(&s, Chromosome::from_genes([4095; 6]), b);
        assert_eq!(lo.position_mm, [200.0, -200.0, -400.0]);
        assert_eq!(hi.epsilon, [0.2, 0.2, 0.5]);
        let phi = PoseParams {
            position_mm: [600.0, 12.3, -45.6],
            epsilon: [0.01, -0.02, 0.1],
        };
        for coding in [GeneCoding::Binary, GeneCoding::Gray] {
            let back = decode(&s, encode(&s, &phi, coding), coding);
            assert!((back.position_mm[0] - 600.0).abs() <= resolution(&s.x_mm) / 2.0 + 1e-9);
            assert!((back.epsilon[2] - 0.1).abs() <= resolution(&s.e3) / 2.0 + 1e-12);
        }
    }

    #[test]
    fn gray_neighbours_differ_in_one_bit() {
        let g = GeneCoding::Gray;
        for code in 0..4095u16 {
            assert_eq!((g.to_bits(code) ^ g.to_bits(code + 1)).count_ones(), 1);
            assert_eq!(g.to_code(g.to_bits(code)), code);
        }
    }

    /// A smooth single-peak objective stands in for Eq. (1).
    fn bowl(target: [f64; 3]) -> impl Fn(&PoseParams) -> f64 {
        move |p: &PoseParams| {
            let d2: f64 = (0..3).map(|i| (p.position_mm[i] - target[i]).powi(2)).sum();
            let e2: f64 = p.epsilon.iter().map(|e| e * e).sum();
            1.0 - (d2 / 1e4 + e2 * 10.0).min(2.0)
        }
    }

    #[test]
    fn converges_and_never_loses_its_best() {
        let f = bowl([640.0, 30.0, -50.0]);
        let mut ga = RmGa::new(GaParams::default(), SearchSpace::default(), 7).unwrap();
        let mut last = f64::NEG_INFINITY;
        for _ in 0..600 {
            ga.step(&f);
            assert!(ga.best().fitness >= last, "elitism keeps the best");
            last = ga.best().fitness;
        }
        let best = ga.best().params;
        assert!((best.position_mm[0] - 640.0).abs() < 5.0, "{best:?}");
        assert!(ga.evaluations() > 600 && ga.iterations() == 600);
    }

    #[test]
    fn best_where_is_the_fittest_gene_taken() {
        let f = bowl([640.0, 30.0, -50.0]);
        let mut ga = RmGa::new(GaParams::default(), SearchSpace::default(), 7).unwrap();
        for _ in 0..20 {
            ga.step(&f);
        }
        let best = ga.best();
        assert_eq!(ga.best_where(|_| true), Some(best));
        assert_eq!(ga.best_where(|_| false), None);
        // Genes left of the best only: the fittest of them, below the best.
        let left = ga
            .best_where(|phi| phi.position_mm[1] < best.params.position_mm[1])
            .unwrap();
        let fittest_left = ga
            .population()
            .iter()
            .map(|ind| (ga.decode(ind.chromosome), ind.fitness))
            .filter(|(phi, _)| phi.position_mm[1] < best.params.position_mm[1])
            .map(|(_, fitness)| fitness)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(left.fitness, fittest_left);
        assert!(left.fitness <= best.fitness);
    }

    #[test]
    fn same_seed_same_run() {
        let f = bowl([500.0, 0.0, 0.0]);
        let run = |seed| {
            let mut ga = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
            for _ in 0..50 {
                ga.step(&f);
            }
            (ga.best(), ga.evaluations())
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3).0, run(4).0);
    }

    #[test]
    fn a_generation_keeps_the_elite_breeds_the_selected_and_spreads_the_rest() {
        let params = GaParams {
            population: 40,
            selection_rate: 0.6,
            mutation_rate: 0.1,
            mutation_bits: 1,
            coding: GeneCoding::Gray,
        };
        let f = bowl([600.0, 0.0, 0.0]);
        let mut ga = RmGa::new(params, SearchSpace::default(), 1).unwrap();
        for _ in 0..30 {
            ga.step(&f);
        }
        let (e0, best) = (ga.evaluations(), ga.population()[0]);
        ga.step(&f);
        // Every place but the elite's is new: P − 1 evaluations.
        assert_eq!(ga.evaluations() - e0, 39);
        assert!(
            ga.population()
                .iter()
                .any(|i| i.chromosome == best.chromosome)
        );
        // The 16 random places spread over the search space: far from the rest.
        let spread = ga.population().iter().filter(|i| i.fitness < 0.5).count();
        assert!(spread >= 10, "{spread} chromosomes off the peak");
    }

    #[test]
    fn mutation_rate_is_the_share_of_mutated_chromosomes() {
        for (population, rate) in [(10, 0.15), (40, 0.1), (60, 0.05)] {
            let params = GaParams {
                population,
                mutation_rate: rate,
                ..GaParams::default()
            };
            let mut ga = RmGa::new(params, SearchSpace::default(), 3).unwrap();
            let trials = 20_000;
            let total: usize = (0..trials).map(|_| ga.mutant_count(population)).sum();
            let share = total as f64 / (trials * population) as f64;
            assert!(
                (share - rate).abs() < 0.003,
                "P = {population}: share {share}, rate {rate}"
            );
        }
    }

    #[test]
    fn bad_parameters_name_their_field() {
        let bad = GaParams {
            selection_rate: f64::NAN,
            ..GaParams::default()
        };
        assert!(
            RmGa::new(bad, SearchSpace::default(), 0).unwrap_err().field == "ga.selection_rate"
        );
        let space = SearchSpace {
            e3: Interval::new(-1.5, 0.5),
            ..SearchSpace::default()
        };
        assert!(RmGa::new(GaParams::default(), space, 0).unwrap_err().field == "space.e3");
    }
}
