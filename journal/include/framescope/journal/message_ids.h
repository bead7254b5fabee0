// The journal MESSAGE_IDs of the events an operator acts on. Each is
// explained in packaging/framescope.catalog (journalctl -x); a test checks
// that every ID here is there. Never reuse an ID for another meaning.
#pragma once

namespace framescope::journal {

inline constexpr const char* kMsgStarted = "058420aac3a74aeda5e4fc6e2dceacdd";
inline constexpr const char* kMsgStopped = "49cc4d91fbfb4b3aae456290fa3cd7b9";
inline constexpr const char* kMsgFrameSelected = "2955d9ded3b14dad93d67f60fa0b7f0e";
inline constexpr const char* kMsgBatchUploaded = "21a7e0821a764f7db21ea9deb6fbb2f1";
inline constexpr const char* kMsgOracleUnreachable = "35d72ba55bff460ebbf0d339d75a2be5";
inline constexpr const char* kMsgOracleBack = "355c99ee99a148bb9ba6391caf7510f3";
inline constexpr const char* kMsgFrameRejected = "2c89dd262a4f4f52b7a167a3aec9186a";
inline constexpr const char* kMsgSpoolQuotaReached = "474ea4aaff36457b9078adb5b31b919a";
inline constexpr const char* kMsgSpoolSpaceBack = "5119d1628a864fada1bb5c1a927a120a";
inline constexpr const char* kMsgDiskFull = "7bef4e5b32404f8ea2f744be8a2f6ff1";
inline constexpr const char* kMsgRetentionShort = "95c420a6e2bc449ea69bd49014ef2a37";
inline constexpr const char* kMsgConfigReloaded = "fb11a31bad9c4323a2ec9c8b54aa9f50";
inline constexpr const char* kMsgConfigRejected = "3041c01d98bc409b9846a5cb8f531dfc";
inline constexpr const char* kMsgWatchdogWithheld = "f12871ef81b844a0a4176887b22d39d1";
inline constexpr const char* kMsgCameraLost = "561e38248267476da7995c9c19acbc4b";
inline constexpr const char* kMsgCameraBack = "0d5b3e7d4b55436ba84c1b2cc5549823";
inline constexpr const char* kMsgRetrainStarted = "7d2832848d214ef7bccfcd08afb7c9b2";
inline constexpr const char* kMsgRetrainPaused = "f26e5515eb46471ea35d56a94c671ac2";
inline constexpr const char* kMsgRetrainFailed = "02e0091d242b4219bc88af307eb3bc44";
inline constexpr const char* kMsgModelPromoted = "c5a74d2e395b47f89d2e7639b26c8ace";
inline constexpr const char* kMsgModelRejected = "d0830a39a61d428ab7474ea4ca8f90b8";
inline constexpr const char* kMsgModelRolledBack = "63537f2db0b446478460cf622e6946c7";

}  // namespace framescope::journal
