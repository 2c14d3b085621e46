//! ROS 2 services on plain RustDDS endpoints that answer every ROS 2 client: each request is
//! answered in the DDS-RPC mapping it came in, decided from what is on the wire, so one service
//! serves Cyclone DDS and Fast DDS clients at the same time with no configuration.
//!
//! The two mappings ROS 2's RMWs speak (topics `rq/<service>Request`, `rr/<service>Reply` alike):
//! - **Cyclone** (rmw_cyclonedds): a 16-byte header in the payload before the request, the client's
//!   `uint64` id and `int64` sequence number; the reply starts with the same header.
//! - **Fast DDS** (rmw_fastrtps, the default RMW of Humble, Jazzy and Kilted): no header; the
//!   request's inline QoS carries a *related sample identity* naming the client's reply reader
//!   (sequence number "unknown"). The reply carries, in its inline QoS, the related sample identity
//!   (that reply reader, or the request writer when none is named; the request's sequence number).
//!
//! The decision ([`Mapping::of`]): a request written by an eProsima participant (vendor id 0x010f,
//! the first two bytes of the writer's GUID prefix), or one whose related sample identity names
//! another entity than its writer or an unknown sequence number, is Fast DDS; anything else is
//! Cyclone. (ros2-client's own clients add a related sample identity naming themselves to their
//! Cyclone-mapped requests: that does not make them Fast DDS.)
//!
//! ros2-client's `Server` is bypassed here: it fixes one mapping per server and hides each
//! request's writer, sequence number and inline QoS; RustDDS gives them all.

use rustdds::no_key::{DataWriter, Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter, SimpleDataReader};
use rustdds::rpc::SampleIdentity;
use rustdds::{GUID, RepresentationIdentifier, SequenceNumber, StatusEvented, WriteOptionsBuilder, bytes::Bytes};
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

/// eProsima's RTPS vendor id (Fast DDS), the first two bytes of its GUID prefixes.
const VENDOR_EPROSIMA: [u8; 2] = [0x01, 0x0f];

/// Why a request cannot be read or a reply cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum RpcError {
    #[error("a Cyclone-mapped request must start with a 16-byte header, got {0} byte(s)")]
    ShortHeader(usize),
    #[error("undecodable request ({mapping} mapping): {reason}")]
    Decode { mapping: &'static str, reason: String },
    #[error("cannot encode the reply: {0}")]
    Encode(String),
    #[error("cannot write the reply: {0}")]
    Write(String),
}

/// rmw_cyclonedds's request/reply header: the client's id and the request's sequence number,
/// echoed unchanged in the reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CycloneHeader {
    pub client: u64,
    pub sequence: i64,
}

/// How one request names its client, and so how its reply must be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mapping {
    /// Header in band; the reply repeats it.
    Cyclone(CycloneHeader),
    /// Identity in inline QoS; the reply carries `reply_to` as its related sample identity, and
    /// `reader` (the client's reply reader, when the request named it) must be matched first.
    FastDds { reply_to: SampleIdentity, reader: Option<GUID> },
}

impl Mapping {
    /// The mapping of a request from `writer` (its sequence number `sn`), whose inline QoS held
    /// `related` (see the module doc for the rule).
    pub fn of(
        writer: GUID,
        sn: SequenceNumber,
        related: Option<SampleIdentity>,
        cyclone_header: impl FnOnce() -> Result<CycloneHeader, RpcError>,
    ) -> Result<Mapping, RpcError> {
        let eprosima = writer.to_bytes()[..2] == VENDOR_EPROSIMA;
        let names_other = related.is_some_and(|r| r.writer_guid != writer || r.sequence_number == SequenceNumber::UNKNOWN);
        if eprosima || names_other {
            let reader = related.map(|r| r.writer_guid).filter(|g| *g != GUID::GUID_UNKNOWN && *g != writer);
            Ok(Mapping::FastDds { reply_to: SampleIdentity { writer_guid: reader.unwrap_or(writer), sequence_number: sn }, reader })
        } else {
            cyclone_header().map(Mapping::Cyclone)
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Mapping::Cyclone(_) => "Cyclone",
            Mapping::FastDds { .. } => "Fast DDS",
        }
    }
}

/// A request or reply payload as it is on the wire (after the 4-byte encapsulation header).
#[derive(Clone, Debug)]
pub struct Payload {
    pub bytes: Bytes,
    pub encoding: RepresentationIdentifier,
}

/// One request as it arrived: payload and the metadata that decides its mapping.
#[derive(Clone, Debug)]
pub struct RawRequest {
    pub payload: Payload,
    pub writer: GUID,
    pub sequence_number: SequenceNumber,
    pub related: Option<SampleIdentity>,
}

/// The mapping of a request (for Cyclone, its header read), before its body is decoded: a request
/// whose body cannot be decoded can still be answered in its mapping.
pub fn request_mapping(raw: &RawRequest) -> Result<Mapping, RpcError> {
    let p = &raw.payload;
    let header = || {
        if p.bytes.len() < 16 {
            return Err(RpcError::ShortHeader(p.bytes.len()));
        }
        rustdds::serialization::deserialize_from_cdr_with_rep_id::<CycloneHeader>(&p.bytes[..16], p.encoding)
            .map(|(h, _)| h)
            .map_err(|e| RpcError::Decode { mapping: "Cyclone", reason: format!("header: {e}") })
    };
    Mapping::of(raw.writer, raw.sequence_number, raw.related, header)
}

/// The request itself, in `mapping` (after the header for Cyclone).
pub fn decode_body<Req: DeserializeOwned>(raw: &RawRequest, mapping: &Mapping) -> Result<Req, RpcError> {
    let p = &raw.payload;
    // The Cyclone header is 16 bytes, a multiple of CDR's largest alignment (8): the request
    // decodes from the rest as from a payload of its own.
    let body = match mapping {
        Mapping::Cyclone(_) => p.bytes.get(16..).ok_or(RpcError::ShortHeader(p.bytes.len()))?,
        Mapping::FastDds { .. } => &p.bytes[..],
    };
    rustdds::serialization::deserialize_from_cdr_with_rep_id::<Req>(body, p.encoding)
        .map(|(req, _)| req)
        .map_err(|e| RpcError::Decode { mapping: mapping.name(), reason: e.to_string() })
}

/// Decodes a request: its mapping, then the request itself.
pub fn decode_request<Req: DeserializeOwned>(raw: &RawRequest) -> Result<(Mapping, Req), RpcError> {
    let mapping = request_mapping(raw)?;
    Ok((mapping, decode_body(raw, &mapping)?))
}

/// Encodes a reply in `mapping` (little-endian CDR): the payload, and the related sample
/// identity its inline QoS must carry (Fast DDS only).
pub fn encode_reply<Resp: Serialize>(mapping: &Mapping, resp: &Resp) -> Result<(Payload, Option<SampleIdentity>), RpcError> {
    let enc = RepresentationIdentifier::CDR_LE;
    let mut buf: Vec<u8> = Vec::with_capacity(256);
    let related = match mapping {
        Mapping::Cyclone(h) => {
            rustdds::serialization::to_writer_with_rep_id(&mut buf, h, enc).map_err(|e| RpcError::Encode(e.to_string()))?;
            None
        }
        Mapping::FastDds { reply_to, .. } => Some(*reply_to),
    };
    rustdds::serialization::to_writer_with_rep_id(&mut buf, resp, enc).map_err(|e| RpcError::Encode(e.to_string()))?;
    Ok((Payload { bytes: Bytes::from(buf), encoding: enc }, related))
}

/// Passes payloads through RustDDS unchanged, so that decoding can depend on the sample's metadata.
pub struct RawAdapter;

/// The decoder of [`RawAdapter`]: copies the bytes.
#[derive(Clone)]
pub struct RawDecoder;

const ENCODINGS: [RepresentationIdentifier; 2] = [RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE];

impl DeserializerAdapter<Payload> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = Payload;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &ENCODINGS
    }
    fn transform_decoded(decoded: Payload) -> Payload {
        decoded
    }
}

impl DefaultDecoder<Payload> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, Payload> for RawDecoder {
    type Error = std::convert::Infallible;
    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<Payload, Self::Error> {
        Ok(Payload { bytes: Bytes::copy_from_slice(input), encoding })
    }
}

impl SerializerAdapter<Payload> for RawAdapter {
    type Error = std::convert::Infallible;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &Payload) -> Result<Bytes, Self::Error> {
        Ok(value.bytes.clone())
    }
}

/// How long a reply waits for its client's reply reader to be matched (rmw_fastrtps's own servers
/// wait up to 100 ms); after that it is written anyway.
const MATCH_WAIT: Duration = Duration::from_millis(500);

/// How long a client participant whose reply reader was not matched within [`MATCH_WAIT`] is
/// answered without waiting (a request writer without a reply reader beside it must not stall the
/// service for every request).
const DEAF_FOR: Duration = Duration::from_secs(10);

/// One service: the request reader and the reply writer, on raw payloads.
pub struct ServiceEndpoints {
    pub requests: SimpleDataReader<Payload, RawAdapter>,
    pub replies: DataWriter<Payload, RawAdapter>,
    matched: std::cell::RefCell<HashSet<GUID>>,
    /// Client participants (GUID prefixes) that had no matched reply reader after a wait, and when.
    deaf: std::cell::RefCell<HashMap<[u8; 12], Instant>>,
}

impl ServiceEndpoints {
    pub fn new(requests: SimpleDataReader<Payload, RawAdapter>, replies: DataWriter<Payload, RawAdapter>) -> ServiceEndpoints {
        ServiceEndpoints { requests, replies, matched: Default::default(), deaf: Default::default() }
    }

    /// Folds the reply writer's match events into the set of matched reply readers.
    fn update_matched(&self) {
        let mut m = self.matched.borrow_mut();
        while let Some(status) = self.replies.try_recv_status() {
            if let rustdds::DataWriterStatus::PublicationMatched { current, reader, .. } = status {
                if current.count_change() > 0 {
                    m.insert(reader);
                } else if current.count_change() < 0 {
                    m.remove(&reader);
                }
            }
        }
    }

    /// Is the reply reader of the client that wrote a request from `client` (in `mapping`)
    /// matched? A Fast DDS request may name that reader; otherwise it is any reader of the
    /// client's participant (the request writer's GUID prefix), as with every Cyclone client.
    fn client_matched(&self, mapping: &Mapping, client: GUID) -> bool {
        self.update_matched();
        let matched = self.matched.borrow();
        match mapping {
            Mapping::FastDds { reader: Some(r), .. } => matched.contains(r),
            _ => matched.iter().any(|g| g.prefix == client.prefix),
        }
    }

    /// Writes `resp` as the reply to a request in `mapping` written by `client`. Replies are
    /// volatile: one written before the client's reply reader is matched would be lost (a client
    /// that has just discovered the service can ask before the service has discovered its reader),
    /// so wait, a bounded time, until it is matched. A client participant that had no reply
    /// reader after one such wait is not waited for again during [`DEAF_FOR`] unless a Fast DDS
    /// request names its reader.
    pub async fn reply<Resp: Serialize>(&self, mapping: &Mapping, client: GUID, resp: &Resp) -> Result<(), RpcError> {
        let (payload, related) = encode_reply(mapping, resp)?;
        let mut prefix = [0u8; 12];
        prefix.copy_from_slice(&client.to_bytes()[..12]);
        let named = matches!(mapping, Mapping::FastDds { reader: Some(_), .. });
        let t0 = Instant::now();
        let deaf = !named && self.deaf.borrow().get(&prefix).is_some_and(|t| t.elapsed() < DEAF_FOR);
        let mut matched = self.client_matched(mapping, client);
        while !matched && !deaf && t0.elapsed() < MATCH_WAIT {
            smol::Timer::after(Duration::from_millis(2)).await;
            matched = self.client_matched(mapping, client);
        }
        if matched {
            self.deaf.borrow_mut().remove(&prefix);
        } else if !named && !deaf {
            let mut d = self.deaf.borrow_mut();
            d.retain(|_, t| t.elapsed() < DEAF_FOR);
            d.insert(prefix, Instant::now());
        }
        let mut opts = WriteOptionsBuilder::new().source_timestamp(rustdds::Timestamp::now());
        if let Some(si) = related {
            opts = opts.related_sample_identity(si);
        }
        self.replies.async_write_with_options(payload, opts.build()).await.map(|_| ()).map_err(|e| RpcError::Write(format!("{e:?}")))
    }
}

impl RawRequest {
    /// The request of one received sample.
    pub fn from_sample(dcc: rustdds::no_key::DeserializedCacheChange<Payload>) -> RawRequest {
        let writer = dcc.writer_guid();
        let related = dcc.related_sample_identity();
        let sequence_number = dcc.sequence_number;
        RawRequest { payload: dcc.into_value(), writer, sequence_number, related }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guid(prefix0: [u8; 2], last: u8) -> GUID {
        let mut b = [7u8; 16];
        b[..2].copy_from_slice(&prefix0);
        b[14] = last;
        b[15] = 0x04;
        GUID::from_bytes(b)
    }

    fn payload(bytes: Vec<u8>) -> Payload {
        Payload { bytes: Bytes::from(bytes), encoding: RepresentationIdentifier::CDR_LE }
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Req {
        a: u32,
        s: String,
    }

    fn cdr<T: Serialize>(v: &T) -> Vec<u8> {
        let mut b = Vec::new();
        rustdds::serialization::to_writer_with_rep_id(&mut b, v, RepresentationIdentifier::CDR_LE).unwrap();
        b
    }

    #[test]
    fn fast_dds_request_is_decoded_without_header_and_answered_by_identity() {
        let w = guid(VENDOR_EPROSIMA, 3);
        let reader = guid(VENDOR_EPROSIMA, 4);
        let raw = RawRequest {
            payload: payload(cdr(&Req { a: 5, s: "x".into() })),
            writer: w,
            sequence_number: SequenceNumber::from(9i64),
            related: Some(SampleIdentity { writer_guid: reader, sequence_number: SequenceNumber::UNKNOWN }),
        };
        let (m, req) = decode_request::<Req>(&raw).unwrap();
        assert_eq!(req, Req { a: 5, s: "x".into() });
        let (p, rsi) = encode_reply(&m, &Req { a: 1, s: "y".into() }).unwrap();
        assert_eq!(rsi, Some(SampleIdentity { writer_guid: reader, sequence_number: SequenceNumber::from(9i64) }));
        assert_eq!(&p.bytes[..], &cdr(&Req { a: 1, s: "y".into() })[..]);
    }

    #[test]
    fn cyclone_request_header_is_echoed() {
        let h = CycloneHeader { client: 0x1122_3344_5566_7788, sequence: 42 };
        let mut bytes = cdr(&h);
        bytes.extend(cdr(&Req { a: 7, s: "abc".into() }));
        // written by a non-eProsima writer; a related identity naming the writer itself (what
        // ros2-client's Cyclone clients add) does not change the mapping
        let w = guid([0x01, 0x10], 3);
        for related in [None, Some(SampleIdentity { writer_guid: w, sequence_number: SequenceNumber::from(1i64) })] {
            let raw = RawRequest { payload: payload(bytes.clone()), writer: w, sequence_number: SequenceNumber::from(1i64), related };
            let (m, req) = decode_request::<Req>(&raw).unwrap();
            assert_eq!(m, Mapping::Cyclone(h));
            assert_eq!(req, Req { a: 7, s: "abc".into() });
            let (p, rsi) = encode_reply(&m, &Req { a: 8, s: "z".into() }).unwrap();
            assert_eq!(rsi, None);
            assert_eq!(&p.bytes[..16], &cdr(&h)[..]);
            assert_eq!(&p.bytes[16..], &cdr(&Req { a: 8, s: "z".into() })[..]);
        }
    }

    #[test]
    fn short_or_garbled_requests_are_errors() {
        let w = guid([0x01, 0x10], 3);
        let raw = RawRequest { payload: payload(vec![1, 2, 3]), writer: w, sequence_number: SequenceNumber::from(1i64), related: None };
        assert!(matches!(decode_request::<Req>(&raw), Err(RpcError::ShortHeader(3))));
        let mut bytes = cdr(&CycloneHeader { client: 1, sequence: 1 });
        bytes.extend([0xff; 6]);
        let raw = RawRequest { payload: payload(bytes), writer: w, sequence_number: SequenceNumber::from(1i64), related: None };
        assert!(matches!(decode_request::<Req>(&raw), Err(RpcError::Decode { mapping: "Cyclone", .. })));
        // the mapping is known although the body is garbled: such a request can be answered
        assert_eq!(request_mapping(&raw).unwrap(), Mapping::Cyclone(CycloneHeader { client: 1, sequence: 1 }));
    }
}
