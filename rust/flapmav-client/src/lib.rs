//! A dm_env_rpc v1 client of flapmav's environment server (`flapmav serve`), in Rust.
//!
//! [`Client`] opens the protocol's `Process` stream over tonic and sends one request at a
//! time, each with a deadline: it creates a world of N vehicles, joins it, steps it with
//! one float32 `[N, A]` action tensor per step and reads the observations it asks for.
//! The tensors, their uids and names are the server's (`flapmav_env.wire`): the action is
//! uid 1, and the observations are found by name in the specs that JoinWorld returns.

use std::collections::HashMap;
use std::time::Duration;

use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::codec::Streaming;

/// The protocol's messages and client, generated from its descriptors (build.rs).
#[allow(missing_docs, clippy::all)]
pub mod dm_env_rpc {
    /// dm_env_rpc v1.
    pub mod v1 {
        tonic::include_proto!("dm_env_rpc.v1");
    }
}
/// `google.rpc.Status`, the error of a refused request.
#[allow(missing_docs, clippy::all)]
pub mod google {
    /// google.rpc.
    pub mod rpc {
        tonic::include_proto!("google.rpc");
    }
}

use dm_env_rpc::v1 as pb;
use pb::environment_request::Payload as Request;
use pb::environment_response::Payload as Response;
use pb::tensor::Payload;

/// The uid of the server's one action.
pub const ACTION_UID: u64 = 1;

/// What went wrong: the server's refusal (its google.rpc code and message) or the transport.
#[derive(Debug)]
pub enum Error {
    /// The server answered with an error status.
    Refused { code: i32, message: String },
    /// The connection failed, broke or missed its deadline.
    Transport(String),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Refused { code, message } => write!(f, "refused (google.rpc code {code}): {message}"),
            Error::Transport(message) => write!(f, "transport: {message}"),
        }
    }
}

impl std::error::Error for Error {}

/// A tensor of one scalar string.
pub fn string(value: &str) -> pb::Tensor {
    pb::Tensor {
        shape: vec![],
        payload: Some(Payload::Strings(pb::tensor::StringArray { array: vec![value.to_string()] })),
    }
}

/// A tensor of one scalar int64.
pub fn int64(value: i64) -> pb::Tensor {
    pb::Tensor { shape: vec![], payload: Some(Payload::Int64s(pb::tensor::Int64Array { array: vec![value] })) }
}

/// A float32 tensor of `shape` (row-major `values`).
pub fn floats(values: Vec<f32>, shape: &[usize]) -> pb::Tensor {
    pb::Tensor {
        shape: shape.iter().map(|&d| d as i32).collect(),
        payload: Some(Payload::Floats(pb::tensor::FloatArray { array: values })),
    }
}

/// One observation: its values as f64 (float32, float64, bool and int64 observations
/// convert exactly) and its shape.
#[derive(Debug, Clone)]
pub struct Observation {
    /// The shape the server sent.
    pub shape: Vec<i32>,
    /// The values, row-major.
    pub values: Vec<f64>,
    /// The dtype's name: "float32", "float64", "bool" or "int64".
    pub dtype: &'static str,
}

impl Observation {
    fn of(tensor: pb::Tensor) -> Result<Self, Error> {
        let (values, dtype): (Vec<f64>, &'static str) = match tensor.payload {
            Some(Payload::Floats(a)) => (a.array.into_iter().map(f64::from).collect(), "float32"),
            Some(Payload::Doubles(a)) => (a.array, "float64"),
            Some(Payload::Bools(a)) => (a.array.into_iter().map(|b| if b { 1.0 } else { 0.0 }).collect(), "bool"),
            Some(Payload::Int64s(a)) => (a.array.into_iter().map(|v| v as f64).collect(), "int64"),
            other => return Err(Error::Transport(format!("unexpected tensor payload {other:?}"))),
        };
        Ok(Observation { shape: tensor.shape, values, dtype })
    }
}

type Opening = (
    pb::environment_client::EnvironmentClient<tonic::transport::Channel>,
    tonic::Request<ReceiverStream<pb::EnvironmentRequest>>,
);

/// A connection to a flapmav server: one `Process` stream.
pub struct Client {
    requests: mpsc::Sender<pb::EnvironmentRequest>,
    /// The stream's responses, once the first request has opened it (a gRPC server may
    /// send its headers only with its first response).
    responses: Option<Streaming<pb::EnvironmentResponse>>,
    opening: Option<Opening>,
    deadline: Duration,
    /// Observation uids by name, from the last JoinWorld.
    pub observation_uids: HashMap<String, u64>,
    /// The action's shape `[N, A]`, from the last JoinWorld.
    pub action_shape: Vec<usize>,
}

impl Client {
    /// Connects to `address` (`http://host:port`), with `deadline` on every call and, if
    /// given, `token` sent as `authorization: Bearer <token>`.
    pub async fn connect(address: &str, deadline: Duration, token: Option<&str>) -> Result<Self, Error> {
        let channel = tokio::time::timeout(
            deadline,
            tonic::transport::Endpoint::from_shared(address.to_string())
                .map_err(|e| Error::Transport(e.to_string()))?
                .connect(),
        )
        .await
        .map_err(|_| Error::Transport(format!("no server answered at {address} within {deadline:?}")))?
        .map_err(|e| Error::Transport(format!("{address}: {e}")))?;
        let client = pb::environment_client::EnvironmentClient::new(channel);
        let (tx, rx) = mpsc::channel(4);
        let mut request = tonic::Request::new(ReceiverStream::new(rx));
        if let Some(token) = token {
            let value = format!("Bearer {token}")
                .parse()
                .map_err(|_| Error::Transport("the token is not valid metadata".into()))?;
            request.metadata_mut().insert("authorization", value);
        }
        Ok(Client {
            requests: tx,
            responses: None,
            opening: Some((client, request)),
            deadline,
            observation_uids: HashMap::new(),
            action_shape: vec![],
        })
    }

    async fn call(&mut self, request: Request) -> Result<Response, Error> {
        self.requests
            .send(pb::EnvironmentRequest { payload: Some(request) })
            .await
            .map_err(|_| Error::Transport("the stream is closed".into()))?;
        let deadline = self.deadline;
        if let Some((mut client, request)) = self.opening.take() {
            let opened = tokio::time::timeout(deadline, client.process(request))
                .await
                .map_err(|_| Error::Transport(format!("the stream did not open within {deadline:?}")))?
                .map_err(|s| Error::Transport(s.to_string()))?;
            self.responses = Some(opened.into_inner());
        }
        let responses = self.responses.as_mut().ok_or_else(|| Error::Transport("the stream is closed".into()))?;
        let response = tokio::time::timeout(deadline, responses.message())
            .await
            .map_err(|_| Error::Transport(format!("no answer within {:?}", self.deadline)))?
            .map_err(|s| Error::Transport(s.to_string()))?
            .ok_or_else(|| Error::Transport("the server ended the stream".into()))?;
        match response.payload {
            Some(Response::Error(status)) => Err(Error::Refused { code: status.code, message: status.message }),
            Some(payload) => Ok(payload),
            None => Err(Error::Transport("an empty response".into())),
        }
    }

    /// Creates a world from its settings; its name.
    pub async fn create_world(&mut self, settings: HashMap<String, pb::Tensor>) -> Result<String, Error> {
        match self.call(Request::CreateWorld(pb::CreateWorldRequest { settings })).await? {
            Response::CreateWorld(r) => Ok(r.world_name),
            other => Err(Error::Transport(format!("unexpected response {other:?}"))),
        }
    }

    /// Joins a world and reads its specs: the observations' uids and the action's shape.
    pub async fn join_world(&mut self, world_name: &str) -> Result<(), Error> {
        let request = pb::JoinWorldRequest { world_name: world_name.to_string(), settings: HashMap::new() };
        let specs = match self.call(Request::JoinWorld(request)).await? {
            Response::JoinWorld(r) => r.specs.ok_or_else(|| Error::Transport("JoinWorld sent no specs".into()))?,
            other => return Err(Error::Transport(format!("unexpected response {other:?}"))),
        };
        self.observation_uids = specs.observations.iter().map(|(uid, spec)| (spec.name.clone(), *uid)).collect();
        let action = specs.actions.get(&ACTION_UID).ok_or_else(|| Error::Transport("no action spec".into()))?;
        self.action_shape = action.shape.iter().map(|&d| d as usize).collect();
        Ok(())
    }

    /// One Step: the `action` (row-major `[N, A]`, or None for the step that starts a
    /// sequence) and the observations `names` asked for, by name.
    pub async fn step(
        &mut self,
        action: Option<Vec<f32>>,
        names: &[&str],
    ) -> Result<HashMap<String, Observation>, Error> {
        let mut uids = Vec::with_capacity(names.len());
        for name in names {
            uids.push(
                *self
                    .observation_uids
                    .get(*name)
                    .ok_or_else(|| Error::Transport(format!("no observation named {name:?}")))?,
            );
        }
        let mut actions = HashMap::new();
        if let Some(values) = action {
            actions.insert(ACTION_UID, floats(values, &self.action_shape));
        }
        let response = match self.call(Request::Step(pb::StepRequest { actions, requested_observations: uids })).await?
        {
            Response::Step(r) => r,
            other => return Err(Error::Transport(format!("unexpected response {other:?}"))),
        };
        let by_uid: HashMap<u64, String> =
            self.observation_uids.iter().map(|(name, uid)| (*uid, name.clone())).collect();
        let mut out = HashMap::new();
        for (uid, tensor) in response.observations {
            let name = by_uid.get(&uid).cloned().unwrap_or_else(|| uid.to_string());
            out.insert(name, Observation::of(tensor)?);
        }
        Ok(out)
    }

    /// Leaves the joined world and destroys it.
    pub async fn leave_and_destroy(&mut self, world_name: &str) -> Result<(), Error> {
        self.call(Request::LeaveWorld(pb::LeaveWorldRequest {})).await?;
        self.call(Request::DestroyWorld(pb::DestroyWorldRequest { world_name: world_name.to_string() })).await?;
        Ok(())
    }
}

/// The test pattern of actions: element (i, j) of step k is ((7k + 3i + j) mod 11) / 10 - 1/2
/// in float32 arithmetic, which a NumPy client computes to the same bits.
pub fn pattern(step: usize, shape: &[usize]) -> Vec<f32> {
    let (n, a) = (shape[0], shape[1]);
    let mut values = Vec::with_capacity(n * a);
    for i in 0..n {
        for j in 0..a {
            values.push(((7 * step + 3 * i + j) % 11) as f32 / 10.0f32 - 0.5f32);
        }
    }
    values
}
