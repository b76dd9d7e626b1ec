//! Instructions and storage traffic of a composed kernel, counted from its naga IR: what one
//! invocation executes on its longest path, which the cost model (`engine::cost`) prices.
//!
//! The count walks the entry point's statements in order, with every call inlined:
//!
//! - one instruction per scalar component of each arithmetic, bitwise, comparison, select,
//!   conversion or built-in expression (a `vec2<f32>` add is two, as a GPU's scalar lanes run
//!   it), one per dynamic index, one per `arrayLength`;
//! - one per load or store of a storage, uniform or workgroup variable, and its bytes when the
//!   variable is a storage buffer (the traffic that goes through the caches); function and
//!   private variables are registers and cost nothing to read or write;
//! - one per branch and per barrier; a branch counts its longer arm (an `if` taken, a `switch`'s
//!   largest case), so the count is the longest path; an `if` on a module constant, which the
//!   compiler folds, counts only the arm it takes;
//! - apart, the words of function and private arrays read or written through an index the
//!   compiler cannot fold (`local_words`): such an access goes to memory (a GPU's local memory;
//!   a SIMD adapter's scratch, read and written lane by lane). An index folds when it is known
//!   (as a trip count's terms are) or is the counter of a loop the compiler unrolls: one of one
//!   trip, or of at most `UNROLL_LIMIT` instructions in all its trips (LLVM's full-unroll
//!   threshold);
//! - a loop counts its body and continuing block times its trip count, which is read from a
//!   `for` loop's header: the counter's start (what is stored into it before the loop; 0 where
//!   that is not a constant, as for lane 0's `corner`), its bound and its step, each a literal, a
//!   module constant, an argument the caller passed as one, a member of the uniform `control`
//!   given to the count (`control.steps`), or arithmetic of those. A loop whose trip count cannot
//!   be read runs once and is counted in `unresolved_loops`.

use std::collections::HashMap;

use naga::{
    AddressSpace, BinaryOperator, Block, Expression, Function, Handle, Literal, Module, Statement,
    TypeInner,
};

use crate::error::{GpuErrorKind, Result};

/// Trip counts past this are taken as unreadable (a counter that never reaches its bound).
const MAX_TRIPS: u64 = 1 << 24;
/// Instructions of a loop's trips in all up to which the compiler unrolls it (LLVM's default
/// full-unroll threshold at -O3), so that its counter indexes arrays as a constant.
const UNROLL_LIMIT: f64 = 300.0;

/// What one invocation executes in one run of an entry point.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Count {
    /// Instructions on the longest path.
    pub instructions: f64,
    /// Loads and stores of storage buffers among them.
    pub storage_accesses: f64,
    /// Bytes those move.
    pub storage_bytes: f64,
    /// Words of function and private arrays read or written through an index the compiler
    /// cannot fold.
    pub local_words: f64,
    /// Loops whose trip count the header does not give, counted as running once.
    pub unresolved_loops: u32,
}

impl Count {
    /// The mean of `counts` (unresolved loops: the most of any).
    pub fn mean(counts: &[Count]) -> Count {
        let n = counts.len().max(1) as f64;
        let mut total = Count::default();
        for c in counts {
            total.add(*c);
        }
        Count {
            instructions: total.instructions / n,
            storage_accesses: total.storage_accesses / n,
            storage_bytes: total.storage_bytes / n,
            local_words: total.local_words / n,
            unresolved_loops: counts.iter().map(|c| c.unresolved_loops).max().unwrap_or(0),
        }
    }

    fn add(&mut self, other: Count) {
        self.instructions += other.instructions;
        self.storage_accesses += other.storage_accesses;
        self.storage_bytes += other.storage_bytes;
        self.local_words += other.local_words;
        self.unresolved_loops += other.unresolved_loops;
    }

    fn times(self, trips: f64) -> Count {
        Count {
            instructions: self.instructions * trips,
            storage_accesses: self.storage_accesses * trips,
            storage_bytes: self.storage_bytes * trips,
            local_words: self.local_words * trips,
            unresolved_loops: self.unresolved_loops,
        }
    }

    fn longer(self, other: Count) -> Count {
        if other.instructions > self.instructions {
            other
        } else {
            self
        }
    }

    fn instruction(&mut self) {
        self.instructions += 1.0;
    }
}

/// Counts what one invocation of `entry` in the WGSL `source` executes, with the members of its
/// uniform `control` named in `control` (e.g. `("steps", 250)`) taken as those values.
pub fn count(source: &str, entry: &str, control: &[(&str, u64)]) -> Result<Count> {
    let invalid = |what: String| GpuErrorKind::Validation(format!("counting the kernel: {what}"));
    let module = naga::front::wgsl::parse_str(source).map_err(|e| invalid(e.message().into()))?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .map_err(|e| invalid(e.as_inner().to_string()))?;
    let index = module
        .entry_points
        .iter()
        .position(|e| e.name == entry)
        .ok_or_else(|| invalid(format!("no entry point `{entry}`")))?;
    let mut counter = Counter {
        module: &module,
        info: &info,
        control,
        memo: HashMap::new(),
    };
    let function = &module.entry_points[index].function;
    let function_info = info.get_entry_point(index);
    let entry = Callee {
        function: None,
        arguments: Vec::new(),
        folded: Vec::new(),
    };
    Ok(counter.function(function, function_info, &entry))
}

/// A function as called: which, and what the caller knows of its arguments.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct Callee {
    function: Option<Handle<Function>>,
    /// Values known before the kernel runs.
    arguments: Vec<Option<i64>>,
    /// Which are the caller's folded indices.
    folded: Vec<bool>,
}

struct Counter<'a> {
    module: &'a Module,
    info: &'a naga::valid::ModuleInfo,
    control: &'a [(&'a str, u64)],
    /// Each function's count, by what its call knows of its arguments.
    memo: HashMap<Callee, Count>,
}

/// One function being walked: its IR, its types, the values of its arguments where the call
/// gave constants, and what was last stored into each local variable.
struct Frame<'a> {
    function: &'a Function,
    info: &'a naga::valid::FunctionInfo,
    callee: Callee,
    /// Counters of the enclosing loops the compiler unrolls.
    unrolled: Vec<Handle<naga::LocalVariable>>,
    stored: HashMap<Handle<naga::LocalVariable>, Handle<Expression>>,
}

impl<'a> Counter<'a> {
    fn function(
        &mut self,
        function: &'a Function,
        info: &'a naga::valid::FunctionInfo,
        callee: &Callee,
    ) -> Count {
        let mut frame = Frame {
            function,
            info,
            callee: callee.clone(),
            unrolled: Vec::new(),
            stored: HashMap::new(),
        };
        for (handle, local) in function.local_variables.iter() {
            if let Some(init) = local.init {
                frame.stored.insert(handle, init);
            }
        }
        self.block(&mut frame, &function.body)
    }

    fn block(&mut self, frame: &mut Frame<'a>, block: &'a Block) -> Count {
        let mut total = Count::default();
        for statement in block.iter() {
            total.add(self.statement(frame, statement));
        }
        total
    }

    fn statement(&mut self, frame: &mut Frame<'a>, statement: &'a Statement) -> Count {
        let mut count = Count::default();
        match statement {
            Statement::Emit(range) => {
                for handle in range.clone() {
                    count.add(self.expression(frame, handle));
                }
            }
            Statement::Block(block) => count = self.block(frame, block),
            Statement::If {
                condition,
                accept,
                reject,
            } => match self.known_condition(frame, *condition) {
                Some(taken) => count = self.block(frame, if taken { accept } else { reject }),
                None => {
                    count.instruction();
                    let accept = self.block(frame, accept);
                    let reject = self.block(frame, reject);
                    count.add(accept.longer(reject));
                }
            },
            Statement::Switch { cases, .. } => {
                count.instruction();
                let mut largest = Count::default();
                for case in cases {
                    largest = largest.longer(self.block(frame, &case.body));
                }
                count.add(largest);
            }
            Statement::Loop {
                body, continuing, ..
            } => {
                let trips = self.trips(frame, body, continuing);
                let walk = |counter: &mut Self, frame: &mut Frame<'a>| {
                    let mut once = counter.block(frame, body);
                    once.add(counter.block(frame, continuing));
                    once
                };
                let mut once = walk(self, frame);
                match trips {
                    Some(trips) => {
                        let unrolled =
                            trips == 1 || trips as f64 * once.instructions <= UNROLL_LIMIT;
                        if let (true, Some(local)) = (unrolled, self.counter_of(frame, body)) {
                            frame.unrolled.push(local);
                            once = walk(self, frame);
                            frame.unrolled.pop();
                        }
                        count.add(once.times(trips as f64));
                    }
                    None => {
                        count.add(once);
                        count.unresolved_loops += 1;
                    }
                }
            }
            Statement::Store { pointer, value } => {
                if let Expression::LocalVariable(local) = frame.function.expressions[*pointer] {
                    frame.stored.insert(local, *value);
                }
                count.add(self.memory_access(frame, *pointer, *value));
            }
            Statement::Call {
                function,
                arguments,
                ..
            } => {
                let key = Callee {
                    function: Some(*function),
                    arguments: arguments.iter().map(|&a| self.value(frame, a)).collect(),
                    folded: arguments.iter().map(|&a| self.folds(frame, a)).collect(),
                };
                if let Some(known) = self.memo.get(&key) {
                    return *known;
                }
                let callee = &self.module.functions[*function];
                let callee_count = self.function(callee, &self.info[*function], &key);
                self.memo.insert(key, callee_count);
                count = callee_count;
            }
            Statement::ControlBarrier(_)
            | Statement::MemoryBarrier(_)
            | Statement::Atomic { .. }
            | Statement::ImageStore { .. }
            | Statement::ImageAtomic { .. }
            | Statement::WorkGroupUniformLoad { .. }
            | Statement::SubgroupBallot { .. }
            | Statement::SubgroupGather { .. }
            | Statement::SubgroupCollectiveOperation { .. } => count.instruction(),
            _ => {}
        }
        count
    }

    /// A load or store through `pointer` of `value`'s type: an instruction, and storage bytes,
    /// where the pointer is into a storage, uniform or workgroup variable.
    fn memory_access(
        &self,
        frame: &Frame,
        pointer: Handle<Expression>,
        value: Handle<Expression>,
    ) -> Count {
        let mut count = Count::default();
        let space = self.space(frame, pointer);
        if matches!(
            space,
            Some(AddressSpace::Storage { .. } | AddressSpace::Uniform | AddressSpace::WorkGroup)
        ) {
            count.instruction();
            if matches!(space, Some(AddressSpace::Storage { .. })) {
                count.storage_accesses += 1.0;
                count.storage_bytes += self.bytes(frame, value);
            }
        } else if !self.indices_fold(frame, pointer) {
            count.local_words += self.bytes(frame, value) / 4.0;
        }
        count
    }

    fn bytes(&self, frame: &Frame, value: Handle<Expression>) -> f64 {
        let ty = frame.info[value].ty.inner_with(&self.module.types);
        f64::from(ty.size(self.module.to_ctx()))
    }

    /// Whether every index on the way from `pointer`'s variable folds.
    fn indices_fold(&self, frame: &Frame, pointer: Handle<Expression>) -> bool {
        match frame.function.expressions[pointer] {
            Expression::Access { base, index } => {
                self.folds(frame, index) && self.indices_fold(frame, base)
            }
            Expression::AccessIndex { base, .. } => self.indices_fold(frame, base),
            _ => true,
        }
    }

    /// Whether the compiler can fold `expr` into a constant: a value known before the kernel
    /// runs, an unrolled loop's counter, or arithmetic of those.
    fn folds(&self, frame: &Frame, expr: Handle<Expression>) -> bool {
        if self.value(frame, expr).is_some() {
            return true;
        }
        match frame.function.expressions[expr] {
            Expression::FunctionArgument(i) => frame
                .callee
                .folded
                .get(i as usize)
                .copied()
                .unwrap_or(false),
            Expression::Binary { left, right, .. } => {
                self.folds(frame, left) && self.folds(frame, right)
            }
            Expression::As { expr, .. } => self.folds(frame, expr),
            _ => self
                .local_of(frame, expr)
                .is_some_and(|local| frame.unrolled.contains(&local)),
        }
    }

    /// The address space `pointer` points into (`None`: a function variable or argument).
    fn space(&self, frame: &Frame, pointer: Handle<Expression>) -> Option<AddressSpace> {
        match frame.function.expressions[pointer] {
            Expression::Access { base, .. } | Expression::AccessIndex { base, .. } => {
                self.space(frame, base)
            }
            Expression::GlobalVariable(g) => Some(self.module.global_variables[g].space),
            _ => None,
        }
    }

    fn expression(&self, frame: &Frame, handle: Handle<Expression>) -> Count {
        let mut count = Count::default();
        let components = || {
            let ty = frame.info[handle].ty.inner_with(&self.module.types);
            match *ty {
                TypeInner::Vector { size, .. } => size as u8 as f64,
                TypeInner::Matrix { columns, rows, .. } => (columns as u8 * rows as u8) as f64,
                _ => 1.0,
            }
        };
        match frame.function.expressions[handle] {
            Expression::Load { pointer } => count = self.memory_access(frame, pointer, handle),
            Expression::Access { base, index } => {
                count.instruction();
                // An array value indexed dynamically is stored to memory to be indexed.
                let is_value = !matches!(
                    frame.info[base].ty.inner_with(&self.module.types),
                    TypeInner::Pointer { .. } | TypeInner::ValuePointer { .. }
                );
                if is_value && !self.folds(frame, index) {
                    count.local_words += self.bytes(frame, handle) / 4.0;
                }
            }
            Expression::ArrayLength(_) => count.instruction(),
            Expression::Unary { .. }
            | Expression::Binary { .. }
            | Expression::Select { .. }
            | Expression::Relational { .. }
            | Expression::Math { .. }
            | Expression::As { .. }
            | Expression::Derivative { .. } => count.instructions += components(),
            Expression::ImageSample { .. }
            | Expression::ImageLoad { .. }
            | Expression::ImageQuery { .. } => count.instruction(),
            _ => {}
        }
        count
    }

    /// The trip count of a `for` loop with this body and continuing block (`None`: not
    /// readable from its header).
    fn trips(&self, frame: &Frame, body: &Block, continuing: &Block) -> Option<u64> {
        let condition = header_condition(body)?;
        let exprs = &frame.function.expressions;
        let Expression::Binary {
            op: comparison,
            left,
            right,
        } = exprs[condition]
        else {
            return None;
        };
        let counter = self.local_of(frame, left)?;
        let bound = self.value(frame, right)?;
        // `counter = counter OP step` in the continuing block.
        let (op, step) = continuing.iter().find_map(|s| match *s {
            Statement::Store { pointer, value }
                if matches!(exprs[pointer], Expression::LocalVariable(l) if l == counter) =>
            {
                match exprs[value] {
                    Expression::Binary { op, left, right }
                        if self.local_of(frame, left) == Some(counter) =>
                    {
                        Some((op, self.value(frame, right)?))
                    }
                    _ => None,
                }
            }
            _ => None,
        })?;
        let mut x = frame
            .stored
            .get(&counter)
            .and_then(|&init| self.value(frame, init))
            .unwrap_or(0);
        let mut trips = 0u64;
        while compare(comparison, x, bound)? {
            trips += 1;
            if trips > MAX_TRIPS {
                return None;
            }
            x = arithmetic(op, x, step)?;
        }
        Some(trips)
    }

    /// The counter of a `for` loop with this body: the local variable its header's condition
    /// compares.
    fn counter_of(&self, frame: &Frame, body: &Block) -> Option<Handle<naga::LocalVariable>> {
        let condition = header_condition(body)?;
        let Expression::Binary { left, .. } = frame.function.expressions[condition] else {
            return None;
        };
        self.local_of(frame, left)
    }

    /// The local variable `expr` loads, if it is a load of one.
    fn local_of(
        &self,
        frame: &Frame,
        expr: Handle<Expression>,
    ) -> Option<Handle<naga::LocalVariable>> {
        match frame.function.expressions[expr] {
            Expression::Load { pointer } => match frame.function.expressions[pointer] {
                Expression::LocalVariable(local) => Some(local),
                _ => None,
            },
            _ => None,
        }
    }

    /// The integer value of `expr` where it is known before the kernel runs.
    fn value(&self, frame: &Frame, expr: Handle<Expression>) -> Option<i64> {
        let exprs = &frame.function.expressions;
        match exprs[expr] {
            Expression::FunctionArgument(i) => {
                frame.callee.arguments.get(i as usize).copied().flatten()
            }
            Expression::Binary { op, left, right } => {
                arithmetic(op, self.value(frame, left)?, self.value(frame, right)?)
            }
            Expression::Load { pointer } => match exprs[pointer] {
                Expression::AccessIndex { base, index } => {
                    let Expression::GlobalVariable(g) = exprs[base] else {
                        return None;
                    };
                    self.control_member(g, index)
                }
                _ => None,
            },
            ref other => self.constant(other, &frame.function.expressions),
        }
    }

    /// A branch's condition where it is a boolean literal or module constant.
    fn known_condition(&self, frame: &Frame, expr: Handle<Expression>) -> Option<bool> {
        let literal = match frame.function.expressions[expr] {
            Expression::Constant(c) => {
                &self.module.global_expressions[self.module.constants[c].init]
            }
            ref other => other,
        };
        match *literal {
            Expression::Literal(Literal::Bool(b)) => Some(b),
            _ => None,
        }
    }

    /// A literal, a module constant, or arithmetic of them, in `arena`.
    fn constant(&self, expr: &Expression, arena: &naga::Arena<Expression>) -> Option<i64> {
        match *expr {
            Expression::Literal(literal) => literal_value(literal),
            Expression::Constant(c) => {
                let init = self.module.constants[c].init;
                self.constant(
                    &self.module.global_expressions[init],
                    &self.module.global_expressions,
                )
            }
            Expression::Binary { op, left, right } => arithmetic(
                op,
                self.constant(&arena[left], arena)?,
                self.constant(&arena[right], arena)?,
            ),
            _ => None,
        }
    }

    /// Member `index` of the uniform `control`, where the count was given its value.
    fn control_member(&self, global: Handle<naga::GlobalVariable>, index: u32) -> Option<i64> {
        let variable = &self.module.global_variables[global];
        if variable.name.as_deref() != Some("control") {
            return None;
        }
        let TypeInner::Struct { members, .. } = &self.module.types[variable.ty].inner else {
            return None;
        };
        let name = members.get(index as usize)?.name.as_deref()?;
        self.control
            .iter()
            .find(|(member, _)| *member == name)
            .map(|&(_, value)| value as i64)
    }
}

/// A `for` loop's condition: `if cond {} else { break; }` first in its body.
fn header_condition(body: &Block) -> Option<Handle<Expression>> {
    body.iter().find_map(|s| match s {
        Statement::Emit(_) => None,
        Statement::If {
            condition,
            accept,
            reject,
        } if accept.is_empty()
            && reject.len() == 1
            && matches!(reject.iter().next(), Some(Statement::Break)) =>
        {
            Some(Some(*condition))
        }
        _ => Some(None),
    })?
}

fn literal_value(literal: Literal) -> Option<i64> {
    match literal {
        Literal::U32(v) => Some(v.into()),
        Literal::I32(v) => Some(v.into()),
        Literal::AbstractInt(v) | Literal::I64(v) => Some(v),
        Literal::U64(v) => i64::try_from(v).ok(),
        _ => None,
    }
}

fn arithmetic(op: BinaryOperator, a: i64, b: i64) -> Option<i64> {
    Some(match op {
        BinaryOperator::Add => a.checked_add(b)?,
        BinaryOperator::Subtract => a.checked_sub(b)?,
        BinaryOperator::Multiply => a.checked_mul(b)?,
        BinaryOperator::Divide => a.checked_div(b)?,
        BinaryOperator::Modulo => a.checked_rem(b)?,
        BinaryOperator::ShiftLeft => a.checked_shl(u32::try_from(b).ok()?)?,
        BinaryOperator::ShiftRight => a.checked_shr(u32::try_from(b).ok()?)?,
        _ => return None,
    })
}

fn compare(op: BinaryOperator, a: i64, b: i64) -> Option<bool> {
    Some(match op {
        BinaryOperator::Less => a < b,
        BinaryOperator::LessEqual => a <= b,
        BinaryOperator::Greater => a > b,
        BinaryOperator::GreaterEqual => a >= b,
        BinaryOperator::NotEqual => a != b,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kernel small enough to count by hand.
    const TINY: &str = "
        struct Control { steps: u32, other: u32 }
        @group(0) @binding(0) var<uniform> control: Control;
        @group(0) @binding(1) var<storage, read_write> data: array<vec2<f32>>;
        const N: u32 = 4u;
        const FOLDED: bool = N <= 2u;
        fn twice(x: f32) -> f32 { return 2.0 * x; }
        fn loop_to(n: u32) -> f32 {
            var s = 0.0;
            for (var i = 0u; i < n; i += 1u) { s += 1.0; }
            return s;
        }
        @compute @workgroup_size(1)
        fn main(@builtin(local_invocation_index) lane: u32) {
            var acc = vec2<f32>(0.0);
            for (var i = 0u; i < N; i += 1u) {
                acc += data[lane + i];
            }
            for (var s = 0u; s < control.steps; s += 8u) {
                acc.x = twice(acc.x);
            }
            for (var h = N; h > 0u; h /= 2u) {
                if lane < h { acc.y += 1.0; } else { acc.y -= 1.0; acc.x -= 1.0; }
            }
            acc.x += loop_to(3u);
            if FOLDED { acc.x += 1.0; } else { acc.x -= 1.0; acc.y -= 1.0; }
            for (var k = lane; k < control.other; k += 1u) { acc.y += 1.0; }
            data[lane] = acc;
        }
    ";

    #[test]
    fn a_tiny_kernel_counts_as_by_hand() {
        let count = count(TINY, "main", &[("steps", 20)]).unwrap();
        // First loop, 4 trips of: i < N (1), branch (1), lane + i (1), the index (1), the
        // load (1), the vec2 add (2), i += 1 (1): 8 each, 32, and 4 loads of 8 bytes.
        // Second, s < 20 by 8: 3 trips of the uniform's load, compare, branch, 2.0 * x and
        // s += 8: 15.
        // Third, h = 4, 2, 1: 3 trips of compare, branch, h /= 2, and the if: its branch, lane
        // < h, and the longer arm (two subtractions): 7 each, 21.
        // loop_to(3): 3 trips of compare, branch, add, increment: 12, and the add after it: 13.
        // The `if` on the constant FOLDED (false): its reject arm only, two subtractions.
        // The last loop's bound is not given: once, the uniform's load, compare, branch, add,
        // increment: 5.
        // The store: its index and itself, 2, and 8 bytes.
        assert_eq!(
            count.instructions,
            32.0 + 15.0 + 21.0 + 13.0 + 2.0 + 5.0 + 2.0
        );
        assert_eq!(count.storage_accesses, 5.0);
        assert_eq!(count.storage_bytes, 5.0 * 8.0);
        assert_eq!(count.unresolved_loops, 1);
    }
}
