//! A TFLite flatbuffer reader for exactly the tables and operators the
//! MediaPipe pose-landmark models use (CONV_2D, DEPTHWISE_CONV_2D, ADD,
//! MAX_POOL_2D, PAD, RESHAPE, RESIZE_BILINEAR, LOGISTIC, DEQUANTIZE).
//!
//! The flatbuffer is read by hand (about a page of code: root offset,
//! vtables, vectors) rather than through the `flatbuffers` crate with code
//! generated from `schema.fbs`, so that every read is bounds-checked and a
//! truncated or corrupted file gives a [`ModelError`] naming the file and the
//! byte offset where reading failed, never a panic. Field numbers follow
//! TensorFlow's `lite/schema/schema.fbs` (schema version 3).
//!
//! Tensor data stays borrowed from the file bytes; FLOAT16 and FLOAT32
//! constants are exposed as raw little-endian bytes, so this module has no
//! float arithmetic (the float reference interpreter and the quantiser,
//! outside `pipeline/`, decode them).

use thiserror::Error;

/// A model file that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("model {file}: {what} at byte offset {offset}")]
pub struct ModelError {
    /// The file (or name) the bytes came from.
    pub file: String,
    /// Byte offset where reading failed.
    pub offset: usize,
    /// What was wrong.
    pub what: String,
}

/// Element type of a tensor (the subset of `TensorType` these files use).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    /// IEEE binary32.
    F32,
    /// IEEE binary16.
    F16,
    /// Signed 32-bit integer.
    I32,
    /// Signed 64-bit integer.
    I64,
}

impl DType {
    /// Bytes per element.
    pub const fn size(self) -> usize {
        match self {
            DType::F16 => 2,
            DType::F32 | DType::I32 => 4,
            DType::I64 => 8,
        }
    }
}

/// One tensor of the graph.
#[derive(Debug, Clone)]
pub struct Tensor<'a> {
    /// Its name in the file.
    pub name: &'a str,
    /// Shape, NHWC for activations, OHWI for conv filters, 1HWO for
    /// depthwise filters.
    pub shape: Vec<usize>,
    /// Element type.
    pub dtype: DType,
    /// Constant data (little-endian), `None` for activations.
    pub data: Option<&'a [u8]>,
}

impl Tensor<'_> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether it has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Spatial padding rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Padding {
    /// TensorFlow `SAME`: output = ceil(input / stride).
    Same,
    /// TensorFlow `VALID`: no padding.
    Valid,
}

/// Fused activation after an operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Act {
    /// None.
    None,
    /// max(x, 0).
    Relu,
    /// clamp(x, 0, 6).
    Relu6,
}

/// An operator with its options; `inputs`/`outputs` index [`Graph::tensors`]
/// (`None` for an absent optional input).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OpKind {
    /// CONV_2D.
    Conv2d {
        /// Padding rule.
        padding: Padding,
        /// (stride_h, stride_w).
        stride: (usize, usize),
        /// Fused activation.
        act: Act,
    },
    /// DEPTHWISE_CONV_2D (depth multiplier 1).
    DepthwiseConv2d {
        /// Padding rule.
        padding: Padding,
        /// (stride_h, stride_w).
        stride: (usize, usize),
        /// Fused activation.
        act: Act,
    },
    /// ADD (with broadcasting of equal or size-1 dimensions).
    Add {
        /// Fused activation.
        act: Act,
    },
    /// MAX_POOL_2D.
    MaxPool2d {
        /// Padding rule.
        padding: Padding,
        /// (stride_h, stride_w).
        stride: (usize, usize),
        /// (filter_h, filter_w).
        filter: (usize, usize),
    },
    /// PAD (constant zero), paddings from a constant INT32 tensor.
    Pad,
    /// RESHAPE.
    Reshape,
    /// RESIZE_BILINEAR.
    ResizeBilinear {
        /// `align_corners`.
        align_corners: bool,
        /// `half_pixel_centers`.
        half_pixel_centers: bool,
    },
    /// LOGISTIC.
    Logistic,
    /// DEQUANTIZE (fp16 constant → f32).
    Dequantize,
}

/// One operator node.
#[derive(Debug, Clone)]
pub struct Op {
    /// What it does.
    pub kind: OpKind,
    /// Input tensor indices.
    pub inputs: Vec<Option<usize>>,
    /// Output tensor indices.
    pub outputs: Vec<usize>,
}

/// The first subgraph of a TFLite model, operators in execution order.
#[derive(Debug, Clone)]
pub struct Graph<'a> {
    /// Every tensor.
    pub tensors: Vec<Tensor<'a>>,
    /// The operators, in the file's (topological) order.
    pub ops: Vec<Op>,
    /// Graph inputs.
    pub inputs: Vec<usize>,
    /// Graph outputs.
    pub outputs: Vec<usize>,
}

impl<'a> Graph<'a> {
    /// Index of the tensor called `name`.
    pub fn tensor_named(&self, name: &str) -> Option<usize> {
        self.tensors.iter().position(|t| t.name == name)
    }

    /// Parses a model. `file` names the bytes in errors.
    pub fn parse(file: &str, bytes: &'a [u8]) -> Result<Self, ModelError> {
        let r = Reader { file, b: bytes };
        r.graph()
    }
}

/// Largest tensor accepted (elements); the landmark model's largest has
/// 256 × 256 × 8.
const MAX_ELEMENTS: usize = 1 << 26;

/// BuiltinOperator codes used here (schema.fbs).
mod code {
    pub const ADD: i32 = 0;
    pub const CONV_2D: i32 = 3;
    pub const DEPTHWISE_CONV_2D: i32 = 4;
    pub const DEQUANTIZE: i32 = 6;
    pub const LOGISTIC: i32 = 14;
    pub const MAX_POOL_2D: i32 = 17;
    pub const RESHAPE: i32 = 22;
    pub const RESIZE_BILINEAR: i32 = 23;
    pub const PAD: i32 = 34;
}

/// Reads tables, vectors and scalars, bounds-checked.
struct Reader<'a, 'f> {
    file: &'f str,
    b: &'a [u8],
}

/// A table: its position and its vtable's position.
#[derive(Clone, Copy)]
struct Table {
    pos: usize,
    vt: usize,
    vt_len: usize,
}

type R<T> = Result<T, ModelError>;

impl<'a> Reader<'a, '_> {
    fn err<T>(&self, offset: usize, what: impl Into<String>) -> R<T> {
        Err(ModelError {
            file: self.file.to_string(),
            offset,
            what: what.into(),
        })
    }

    fn bytes(&self, at: usize, n: usize) -> R<&'a [u8]> {
        match at.checked_add(n) {
            Some(end) if end <= self.b.len() => Ok(&self.b[at..end]),
            _ => self.err(
                at,
                format!("read of {n} bytes past the end ({} bytes)", self.b.len()),
            ),
        }
    }

    fn u8(&self, at: usize) -> R<u8> {
        Ok(self.bytes(at, 1)?[0])
    }

    fn u16(&self, at: usize) -> R<u16> {
        let s = self.bytes(at, 2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }

    fn u32(&self, at: usize) -> R<u32> {
        let s = self.bytes(at, 4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }

    fn i32(&self, at: usize) -> R<i32> {
        let s = self.bytes(at, 4)?;
        Ok(i32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }

    /// Follows the unsigned offset stored at `at`.
    fn follow(&self, at: usize) -> R<usize> {
        let off = self.u32(at)? as usize;
        let to = at.checked_add(off).filter(|&t| t < self.b.len());
        match to {
            Some(t) => Ok(t),
            None => self.err(at, format!("offset {off} points past the end")),
        }
    }

    fn table(&self, pos: usize) -> R<Table> {
        let soff = i64::from(self.i32(pos)?);
        let vt = i64::try_from(pos).unwrap_or(i64::MAX) - soff;
        let vt = match usize::try_from(vt) {
            Ok(v) if v < self.b.len() => v,
            _ => return self.err(pos, "vtable offset out of range"),
        };
        let vt_len = usize::from(self.u16(vt)?);
        if vt_len < 4 || vt_len % 2 != 0 {
            return self.err(vt, format!("bad vtable size {vt_len}"));
        }
        self.bytes(vt, vt_len)?;
        Ok(Table { pos, vt, vt_len })
    }

    /// Position of field `i` of `t`, `None` when absent.
    fn field(&self, t: Table, i: usize) -> R<Option<usize>> {
        let slot = 4 + 2 * i;
        if slot + 2 > t.vt_len {
            return Ok(None);
        }
        let off = usize::from(self.u16(t.vt + slot)?);
        if off == 0 {
            return Ok(None);
        }
        Ok(Some(t.pos + off))
    }

    fn field_u8(&self, t: Table, i: usize, default: u8) -> R<u8> {
        match self.field(t, i)? {
            Some(p) => self.u8(p),
            None => Ok(default),
        }
    }

    fn field_i32(&self, t: Table, i: usize, default: i32) -> R<i32> {
        match self.field(t, i)? {
            Some(p) => self.i32(p),
            None => Ok(default),
        }
    }

    fn field_u32(&self, t: Table, i: usize, default: u32) -> R<u32> {
        match self.field(t, i)? {
            Some(p) => self.u32(p),
            None => Ok(default),
        }
    }

    fn field_table(&self, t: Table, i: usize) -> R<Option<Table>> {
        match self.field(t, i)? {
            Some(p) => Ok(Some(self.table(self.follow(p)?)?)),
            None => Ok(None),
        }
    }

    /// A vector field: (position of the first element, length).
    fn field_vec(&self, t: Table, i: usize, elem: usize) -> R<Option<(usize, usize)>> {
        let Some(p) = self.field(t, i)? else {
            return Ok(None);
        };
        let v = self.follow(p)?;
        let n = self.u32(v)? as usize;
        let Some(bytes) = n.checked_mul(elem) else {
            return self.err(v, format!("vector length {n} too large"));
        };
        self.bytes(v + 4, bytes)?;
        Ok(Some((v + 4, n)))
    }

    fn field_tables(&self, t: Table, i: usize) -> R<Vec<Table>> {
        let Some((start, n)) = self.field_vec(t, i, 4)? else {
            return Ok(Vec::new());
        };
        (0..n)
            .map(|k| self.table(self.follow(start + 4 * k)?))
            .collect()
    }

    fn field_i32s(&self, t: Table, i: usize) -> R<Vec<i32>> {
        let Some((start, n)) = self.field_vec(t, i, 4)? else {
            return Ok(Vec::new());
        };
        (0..n).map(|k| self.i32(start + 4 * k)).collect()
    }

    fn field_str(&self, t: Table, i: usize) -> R<&'a str> {
        let Some((start, n)) = self.field_vec(t, i, 1)? else {
            return Ok("");
        };
        match std::str::from_utf8(self.bytes(start, n)?) {
            Ok(s) => Ok(s),
            Err(_) => self.err(start, "string is not UTF-8"),
        }
    }

    fn index(&self, at: usize, v: i32, n: usize, what: &str) -> R<usize> {
        match usize::try_from(v) {
            Ok(i) if i < n => Ok(i),
            _ => self.err(at, format!("{what} index {v} out of range (< {n})")),
        }
    }

    fn graph(&self) -> R<Graph<'a>> {
        if self.b.len() < 8 {
            return self.err(self.b.len(), "file too short for a flatbuffer header");
        }
        if self.bytes(4, 4)? != b"TFL3" {
            return self.err(4, "missing TFL3 file identifier");
        }
        let model = self.table(self.follow(0)?)?;
        let codes = self
            .field_tables(model, 1)?
            .into_iter()
            .map(|oc| {
                let dep = i32::from(self.field_u8(oc, 0, 0)?);
                let full = self.field_i32(oc, 3, 0)?;
                Ok(dep.max(full))
            })
            .collect::<R<Vec<i32>>>()?;
        let buffers = self.field_tables(model, 4)?;
        let subgraphs = self.field_tables(model, 2)?;
        let Some(&sg) = subgraphs.first() else {
            return self.err(model.pos, "model has no subgraph");
        };

        let mut tensors = Vec::new();
        for t in self.field_tables(sg, 0)? {
            let shape = self
                .field_i32s(t, 0)?
                .into_iter()
                .map(|d| self.index(t.pos, d, 1 << 24, "dimension"))
                .collect::<R<Vec<usize>>>()?;
            let dtype = match self.field_u8(t, 1, 0)? {
                0 => DType::F32,
                1 => DType::F16,
                2 => DType::I32,
                4 => DType::I64,
                other => return self.err(t.pos, format!("unsupported tensor type {other}")),
            };
            let buf = self.field_u32(t, 2, 0)? as usize;
            let data = if buf == 0 {
                None
            } else {
                let Some(&bt) = buffers.get(buf) else {
                    return self.err(t.pos, format!("buffer index {buf} out of range"));
                };
                match self.field_vec(bt, 0, 1)? {
                    Some((start, n)) if n > 0 => Some(self.bytes(start, n)?),
                    _ => None,
                }
            };
            let elems = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
            if elems.is_none_or(|n| n > MAX_ELEMENTS) {
                return self.err(t.pos, format!("tensor shape {shape:?} too large"));
            }
            let tensor = Tensor {
                name: self.field_str(t, 3)?,
                shape,
                dtype,
                data,
            };
            if let Some(d) = tensor.data {
                if d.len() != tensor.len() * dtype.size() {
                    return self.err(
                        t.pos,
                        format!(
                            "tensor {} holds {} bytes, its shape needs {}",
                            tensor.name,
                            d.len(),
                            tensor.len() * dtype.size()
                        ),
                    );
                }
            }
            tensors.push(tensor);
        }
        let nt = tensors.len();
        let ios = |i: usize| -> R<Vec<usize>> {
            self.field_i32s(sg, i)?
                .into_iter()
                .map(|v| self.index(sg.pos, v, nt, "graph tensor"))
                .collect()
        };
        let inputs = ios(1)?;
        let outputs = ios(2)?;

        let mut ops = Vec::new();
        for o in self.field_tables(sg, 3)? {
            let ci = self.field_u32(o, 0, 0)? as usize;
            let Some(&code) = codes.get(ci) else {
                return self.err(o.pos, format!("opcode index {ci} out of range"));
            };
            let ins = self
                .field_i32s(o, 1)?
                .into_iter()
                .map(|v| {
                    if v < 0 {
                        Ok(None)
                    } else {
                        self.index(o.pos, v, nt, "input tensor").map(Some)
                    }
                })
                .collect::<R<Vec<_>>>()?;
            let outs = self
                .field_i32s(o, 2)?
                .into_iter()
                .map(|v| self.index(o.pos, v, nt, "output tensor"))
                .collect::<R<Vec<_>>>()?;
            let opt = self.field_table(o, 4)?;
            let kind = self.op_kind(o.pos, code, opt)?;
            let (need_in, need_out) = match kind {
                OpKind::Conv2d { .. } | OpKind::DepthwiseConv2d { .. } => (2, 1),
                OpKind::Add { .. } | OpKind::Pad | OpKind::Reshape => (2, 1),
                OpKind::ResizeBilinear { .. } => (2, 1),
                _ => (1, 1),
            };
            if ins.len() < need_in
                || outs.len() < need_out
                || ins[..need_in].iter().any(Option::is_none)
            {
                return self.err(o.pos, format!("operator {code} lacks inputs or outputs"));
            }
            ops.push(Op {
                kind,
                inputs: ins,
                outputs: outs,
            });
        }
        Ok(Graph {
            tensors,
            ops,
            inputs,
            outputs,
        })
    }

    fn padding(&self, at: usize, v: u8) -> R<Padding> {
        match v {
            0 => Ok(Padding::Same),
            1 => Ok(Padding::Valid),
            _ => self.err(at, format!("unknown padding {v}")),
        }
    }

    fn act(&self, at: usize, v: u8) -> R<Act> {
        match v {
            0 => Ok(Act::None),
            1 => Ok(Act::Relu),
            3 => Ok(Act::Relu6),
            _ => self.err(at, format!("unsupported fused activation {v}")),
        }
    }

    fn stride(&self, at: usize, t: Table, wi: usize, hi: usize) -> R<(usize, usize)> {
        let w = self.field_i32(t, wi, 1)?;
        let h = self.field_i32(t, hi, 1)?;
        Ok((
            self.index(at, h, 65, "stride")?.max(1),
            self.index(at, w, 65, "stride")?.max(1),
        ))
    }

    fn op_kind(&self, at: usize, code: i32, opt: Option<Table>) -> R<OpKind> {
        let need = |o: Option<Table>| match o {
            Some(t) => Ok(t),
            None => self.err(at, format!("operator {code} has no options")),
        };
        Ok(match code {
            code::CONV_2D => {
                let t = need(opt)?;
                if self.field_i32(t, 4, 1)? != 1 || self.field_i32(t, 5, 1)? != 1 {
                    return self.err(t.pos, "dilated convolution is not supported");
                }
                OpKind::Conv2d {
                    padding: self.padding(t.pos, self.field_u8(t, 0, 0)?)?,
                    stride: self.stride(t.pos, t, 1, 2)?,
                    act: self.act(t.pos, self.field_u8(t, 3, 0)?)?,
                }
            }
            code::DEPTHWISE_CONV_2D => {
                let t = need(opt)?;
                if self.field_i32(t, 3, 1)? != 1 {
                    return self.err(t.pos, "depth multiplier other than 1 is not supported");
                }
                if self.field_i32(t, 5, 1)? != 1 || self.field_i32(t, 6, 1)? != 1 {
                    return self.err(t.pos, "dilated convolution is not supported");
                }
                OpKind::DepthwiseConv2d {
                    padding: self.padding(t.pos, self.field_u8(t, 0, 0)?)?,
                    stride: self.stride(t.pos, t, 1, 2)?,
                    act: self.act(t.pos, self.field_u8(t, 4, 0)?)?,
                }
            }
            code::ADD => OpKind::Add {
                act: match opt {
                    Some(t) => self.act(t.pos, self.field_u8(t, 0, 0)?)?,
                    None => Act::None,
                },
            },
            code::MAX_POOL_2D => {
                let t = need(opt)?;
                let fw = self.field_i32(t, 3, 1)?;
                let fh = self.field_i32(t, 4, 1)?;
                OpKind::MaxPool2d {
                    padding: self.padding(t.pos, self.field_u8(t, 0, 0)?)?,
                    stride: self.stride(t.pos, t, 1, 2)?,
                    filter: (
                        self.index(t.pos, fh, 65, "filter")?.max(1),
                        self.index(t.pos, fw, 65, "filter")?.max(1),
                    ),
                }
            }
            code::PAD => OpKind::Pad,
            code::RESHAPE => OpKind::Reshape,
            code::RESIZE_BILINEAR => {
                let (ac, hp) = match opt {
                    Some(t) => (self.field_u8(t, 2, 0)? != 0, self.field_u8(t, 3, 0)? != 0),
                    None => (false, false),
                };
                OpKind::ResizeBilinear {
                    align_corners: ac,
                    half_pixel_centers: hp,
                }
            }
            code::LOGISTIC => OpKind::Logistic,
            code::DEQUANTIZE => OpKind::Dequantize,
            other => return self.err(at, format!("unsupported operator code {other}")),
        })
    }
}

impl Graph<'_> {
    /// The operators needed to compute `targets`, in execution order
    /// (backward reachability; the segmentation and heatmap decoders of the
    /// landmark model drop out when only the landmarks are asked for).
    pub fn ops_for(&self, targets: &[usize]) -> Vec<usize> {
        let mut producer = vec![None; self.tensors.len()];
        for (i, op) in self.ops.iter().enumerate() {
            for &o in &op.outputs {
                producer[o] = Some(i);
            }
        }
        let mut need = vec![false; self.ops.len()];
        let mut stack: Vec<usize> = targets.to_vec();
        while let Some(t) = stack.pop() {
            if let Some(p) = producer.get(t).copied().flatten() {
                if !need[p] {
                    need[p] = true;
                    stack.extend(self.ops[p].inputs.iter().flatten().copied());
                }
            }
        }
        (0..self.ops.len()).filter(|&i| need[i]).collect()
    }
}

/// Padding before the first row and column (TFLite's SAME rule puts the
/// odd pixel after).
pub fn pad_before(
    padding: Padding,
    inp: (usize, usize),
    out: (usize, usize),
    k: (usize, usize),
    stride: (usize, usize),
) -> (usize, usize) {
    match padding {
        Padding::Valid => (0, 0),
        Padding::Same => {
            let p = |i: usize, o: usize, k: usize, s: usize| {
                ((o.saturating_sub(1)) * s + k).saturating_sub(i) / 2
            };
            (
                p(inp.0, out.0, k.0, stride.0),
                p(inp.1, out.1, k.1, stride.1),
            )
        }
    }
}
